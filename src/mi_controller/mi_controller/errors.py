"""Typed errors of the controller package."""

from mi_common.errors import MiError


class ControllerError(MiError):
    """A malformed reference or aircraft input, or a closed-loop run that cannot proceed."""
