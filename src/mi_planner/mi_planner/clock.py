"""The planner's clocks: `time.perf_counter` in real time, a counting clock for determinism."""


class CountingClock:
    """A deterministic clock: each call returns `tick` [s] more than the previous one (from 0).

    Replaces `time.perf_counter` in the planner so its wall-time budgets become call-count
    budgets: the search calls it about twice per expansion.
    """

    def __init__(self, tick: float) -> None:
        self.tick = tick
        self.calls = 0

    def __call__(self) -> float:
        self.calls += 1
        return self.calls * self.tick
