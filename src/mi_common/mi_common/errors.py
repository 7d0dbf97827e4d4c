"""Base of the project's typed exceptions."""


class MiError(Exception):
    """Bad input, a bad file or an impossible condition, explained in one line.

    Every package's typed errors derive from it; the `mi` command line prints it without a
    traceback and exits with status 2, and nodes log it and keep running.
    """


class InvalidMessageError(MiError):
    """A received message fails validation; `field` names the offending field (dotted path)."""

    def __init__(self, field: str, detail: str) -> None:
        super().__init__(f'{field}: {detail}')
        self.field = field


class FileFormatError(MiError):
    """A data file is missing, truncated, corrupt, or of another format or format version."""


class InvalidStateError(MiError):
    """A measured flight state has the wrong shape or holds non-finite values."""
