"""The decision period on the states' sim time: which AircraftStates the sensor and the planner act
on, and on which ones lockstep waits for their word (the harness's dt, mi_planner.profile).

Decision states are those stamped at a whole multiple of the period (state k at the FDM's 100 Hz
and the default 0.1 s: every k divisible by 10); the FDM publishes them on a topic of their own,
aircraft/decision_state, which is all the sensor and the planner take. In lockstep every one
arrives, so a node acts on exactly those; in real time a decision state missed (the node was
still busy) moves the decision to the next state that comes. Integer nanoseconds throughout, so
no sum of floats drifts off the multiples.
"""

from mi_common.errors import MiError

NS_PER_S = 1_000_000_000


class Cadence:
    """Due on the first state stamped at or after each multiple of `period` [s] of sim time."""

    def __init__(self, period: float) -> None:
        if not period > 0:
            raise MiError(f'decision period must be > 0 s, got {period}')
        self.period_ns = round(period * NS_PER_S)
        self.next_ns = -1  # [ns] sim time of the next decision; -1: the first state is due

    def on_grid(self, stamp_ns: int) -> bool:
        """The state stamped `stamp_ns` [ns] is a decision state (lockstep waits for it)."""
        return stamp_ns % self.period_ns == 0

    def due(self, stamp_ns: int) -> bool:
        """Act on the state stamped `stamp_ns` [ns]: True once per period (module docstring)."""
        if stamp_ns < self.next_ns:
            return False
        self.next_ns = (stamp_ns // self.period_ns + 1) * self.period_ns
        return True
