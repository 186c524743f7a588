"""ccfg.kg."""
