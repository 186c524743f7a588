"""ccfg.synthesis."""
