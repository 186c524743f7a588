"""Measuring the touch-code transfer: the metric (:mod:`.metrics`), the encoded test set
(:mod:`.testset`), Table 1 and the ablations (:mod:`.table1`), real scans (:mod:`.ycb`), the live import
(:mod:`.live_import`), speed (:mod:`.bench`), the figure (:mod:`.figure`) and the report files
(:mod:`.report`)."""
