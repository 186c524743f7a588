"""ccfg.service."""
