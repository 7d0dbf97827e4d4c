"""Typed errors of the flight model (mi_fdm)."""

from mi_common.errors import MiError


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
