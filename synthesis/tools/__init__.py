"""Tooling around the synthesis core: speed benchmarks (:mod:`.bench`), evaluation on catalog test
objects (:mod:`.evaluate`), rotation-prior labels (:mod:`.label_rotations`) and figures
(:mod:`.figure`). Nothing in the core imports these."""
