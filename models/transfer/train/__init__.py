"""Trainers of the transfer models: the auto-encoder (:mod:`.ae`), the group classifiers
(:mod:`.classifiers`), the GAT (:mod:`.gat`), and the pipeline ``ccfg train`` runs (:mod:`.pipeline`)."""
