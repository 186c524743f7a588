"""``python -m ccfg.service.cli``."""

from ccfg.service.cli import main

main()
