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


class FdmError(MiError):
    """Base of the flight model's errors (mi_fdm)."""


class InvalidCommandError(FdmError):
    """A control command was not finite (NaN or inf); the state was not advanced."""


class DivergedError(FdmError):
    """Integration produced a non-finite state; the state stays at the last good value."""


class GroundContactError(FdmError):
    """The aircraft reached the ground altitude; the state stays at the last airborne value."""


class TrimError(FdmError):
    """No trim exists for the requested condition (stall, thrust or deflection limit, solver)."""
