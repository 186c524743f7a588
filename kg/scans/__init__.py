"""Real scans with ground-truth part labels made from their geometry (the YCB objects).

:mod:`.ycb` finds and loads the scans and labels them, :mod:`.rules` holds the frame and rule
machinery the labels are written in (``ycb_labels.yaml``), :mod:`.sheet` draws ``docs/ycb_labels.png``.
"""

from ccfg.kg.scans.ycb import (
    ENV_VAR,
    LabelledScan,
    ScanFolderError,
    UnlabelledScan,
    labelled_scan,
    labelled_scans,
    scan_folder,
    unlabelled_scans,
)

__all__ = [
    "ENV_VAR",
    "LabelledScan",
    "ScanFolderError",
    "UnlabelledScan",
    "labelled_scan",
    "labelled_scans",
    "scan_folder",
    "unlabelled_scans",
]
