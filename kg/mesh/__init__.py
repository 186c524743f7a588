"""Meshes with part labels (:mod:`.labelled`: PLY in and out, units) and surface sampling
(:mod:`.sampling`: farthest-point order, the per-object sample cache)."""
