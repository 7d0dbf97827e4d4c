"""Typed errors of mi_sensor; every one is a `mi_common.errors.MiError` with a one-line message."""

from mi_common.errors import MiError


class SensorError(MiError):
    """Base of the obstacle-world and range-sensor errors."""


class InvalidObstacleError(SensorError):
    """An obstacle with a non-finite number, a radius <= 0, a zero-length wall or a bad id."""


class FieldError(SensorError):
    """An obstacle field that cannot be generated, read or written; names the file and key."""


class InvalidPositionError(SensorError):
    """A sensor update at a non-finite or malformed aircraft position."""
