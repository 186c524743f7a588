"""Benchmarks of the whole service: pipeline stages, load, knowledge-graph scale (``ccfg bench ...``)."""
