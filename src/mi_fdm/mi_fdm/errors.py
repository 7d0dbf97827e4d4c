"""Base of the project's typed exceptions."""


class MiError(Exception):
    """Bad input, a bad file or an impossible condition, explained in one line.

    Every package's typed errors derive from it; the `mi` command line prints it without a
    traceback and exits with status 2, and nodes log it and keep running.
    """
