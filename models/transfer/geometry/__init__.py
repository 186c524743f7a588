"""Point-cloud geometry for the transfer models: normalisation and augmentation (:mod:`.normalise`),
farthest-point sampling, ball query and interpolation indices (:mod:`.neighbours`), and the per-object
cache of both under ``$CCFG_HOME`` (:mod:`.cache`)."""
