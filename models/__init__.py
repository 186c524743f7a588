"""ccfg.models."""
