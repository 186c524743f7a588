"""The base of every error ccfg reports to a user as a one-line message."""


class CcfgError(Exception):
    """An error with a message fit for a user: the CLI prints it as ``error: <message>``."""
