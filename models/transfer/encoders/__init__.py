"""Point-cloud encoders: a PointNet (:mod:`.pointnet`) and a lean PointNet++ with feature
propagation to any query points (:mod:`.pointnet2`)."""
