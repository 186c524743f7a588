"""Meshes with part labels (:mod:`.labelled`: PLY in and out, units), surface sampling
(:mod:`.sampling`: farthest-point order, the per-object sample cache) and object frames
(:mod:`.frame`: units guard and the PCA frame every mesh from elsewhere is normalised into)."""
