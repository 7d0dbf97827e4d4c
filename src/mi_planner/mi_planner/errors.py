"""Typed errors of the planner package."""

from mi_common.errors import MiError


class LibraryError(MiError):
    """A primitive or connection library is missing, corrupt, or does not fit this model."""


class PlanningError(MiError):
    """Hybrid A* found no plan (no path, start in collision, or out of time)."""
