"""What the planner node decides, without ROS: Algorithm 1 on a stream of states and obstacle maps.

A `PlannerSession` wraps the Replanner (mi_planner.interruption) with the node's policy:
- pacing: one Algorithm 1 step on every decision state, every `step_period` [s] of the states'
  sim time (mi_common.cadence: the states stamped at its multiples, as the harness's dt);
- start: the first plan starts from the first state, in the start trim when that state is step 0
  (a fresh flight), else (a planner restarted mid-flight) in the library trim nearest to the
  aircraft's airspeed, flight-path angle and turn rate (mi_planner.recovery), at its pose;
- re-plans: every step hands the Replanner the state as flown, where a re-plan starts with
  `replan_from='flown'` (its pose and eq. 1 state, as the harness hands it the FDM's);
- failsafe: while the FDM flies its failsafe (the controller is silent) the reference no longer
  says where the aircraft is, so every step that finds the aircraft more than half the bumper off
  the reference re-plans from its pose, in the trim nearest its motion;
- obstacle maps merge by obstacle id: obstacles stay known once received, so a restarted sensor
  (which starts over from an empty map) takes nothing away.

World frame NED [m], headings clockwise from north [rad], times [s] of sim time.
"""

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from mi_common.cadence import NS_PER_S, Cadence
from mi_common.flight_state import FlightState
from mi_planner.interruption import Decision, FlownState, Replanner
from mi_planner.library import PSI
from mi_planner.plan import reference_pose
from mi_planner.recovery import nearest_trim, turn_rate_of
from mi_sensor.geometry import Obstacle, ObstacleSet

PHI, THETA, Q, R = 2, 3, 7, 8  # eq. 1 state columns [alpha beta phi theta psi u p q r]


@dataclass(frozen=True)
class Measured:
    """One checked aircraft state: step number, sim time [s], the decoded state, airspeed
    [m/s]."""

    step: int
    time: float
    flight: FlightState
    airspeed: float


class PlannerSession:
    """The planner node's decisions (module docstring); `start_trim` is a trim id."""

    def __init__(self, replanner: Replanner, start_trim: int, step_period: float) -> None:
        self.replanner = replanner
        self.start_trim = start_trim
        self.known: dict[int, Obstacle] = {}
        self.obstacles = ObstacleSet()
        self.revision = 0             # counts the changes of the merged map
        self.failsafe = False         # the FDM flies its failsafe
        self.cadence = Cadence(step_period)
        self.first_trim: int | None = None  # the trim of the first plan, once planned

    @property
    def planning(self) -> bool:
        """A plan exists (the first state has been planned from)."""
        return self.replanner.plan is not None

    def merge_obstacles(self, obstacles: Iterable[Obstacle]) -> bool:
        """Merge a map by obstacle id; True when it changed what is known."""
        changed = [o for o in obstacles if self.known.get(o.id) != o]
        if changed:
            self.known.update((o.id, o) for o in changed)
            self.obstacles = ObstacleSet(self.known.values())
            self.revision += 1
        return bool(changed)

    def set_failsafe(self, failsafe: bool) -> bool:
        """Record the FDM's failsafe status; True when it has just begun."""
        began = failsafe and not self.failsafe
        self.failsafe = failsafe
        return began

    def step(self, state: Measured) -> Decision | None:
        """One Algorithm 1 step when due at the state's time, else None."""
        now = state.time
        if not self.cadence.due(round(now * NS_PER_S)):
            return None
        flight = state.flight
        heading = float(flight.state[PSI])
        if self.replanner.plan is None:
            self.first_trim = self.start_trim if state.step == 0 else self.trim_of_motion(state)
            return self.replanner.start(now, self.first_trim, flight.position, heading,
                                        self.obstacles)
        if self.failsafe and self.off_plan(now, flight.position):
            return self.replanner.start(now, self.trim_of_motion(state), flight.position,
                                        heading, self.obstacles,
                                        'FDM failsafe: re-planned from the aircraft')
        return self.replanner.step(now, self.obstacles, self.revision,
                                   FlownState(flight.position, heading, flight.state))

    def off_plan(self, now: float, position: np.ndarray) -> bool:
        """The aircraft at position (3,) NED [m] is more than half the bumper off the plan."""
        plan = self.replanner.plan
        reference = reference_pose(self.replanner.trajectory, now - plan.start_time).position
        return float(np.linalg.norm(position - reference)) > 0.5 * self.replanner.settings.bumper

    def trim_of_motion(self, state: Measured) -> int:
        """The library trim nearest the aircraft's airspeed, flight-path angle, turn rate."""
        v, x = state.flight.velocity, state.flight.state  # NED
        return nearest_trim(self.replanner.library.trims, state.airspeed,
                            math.atan2(-v[2], math.hypot(v[1], v[0])),
                            turn_rate_of(x[PHI], x[THETA], x[Q], x[R]))
