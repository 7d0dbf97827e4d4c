"""The flight-setup profile: how a flight is planned, in one object that every entry point reads.

A `FlightProfile` holds Algorithm 1's settings (`ReplannerSettings`: t_h, bumper, connections
per decision, budgets), Hybrid A*'s (`SearchSettings`), the field (`mi_sensor.field`
`FieldSettings`), the decision period [s of sim time] between Algorithm 1 steps (the harness's
dt, the planner node's `step_period`), the clock tick [s per call] on which the planner's
wall-time budgets run in deterministic flights (`mi_planner.clock.CountingClock`) and the
flight's time limit [s of sim time].

Named profiles:
- `reported`: the Sec. IV.D tables (docs/results/fields) and the default of `mi run` and of the
  planner node's parameters (graph.yaml): t_h 1 s and 400 connections per decision, chosen on
  the development seeds 0-99 only (docs/results/fields/tuning.md): t_h 1 s instead of 2 s lets
  the planner interrupt again sooner when the next obstacle appears, 400 instead of 200
  connections reach further down the queue within the same 80 ms budget; the bumper stays 10 m
  (the FDM's largest tracking error on those seeds is about half of it); 50 us per clock call,
  about the wall time per call on this 2-core machine (mean planning time / clock calls over
  kinematic flights of seeds 0-4). Re-plans start from the flown state (`replan_from`
  'flown', issue 14 point 4): on the development seeds 0-19 it was never behind the reference
  start in any air (calm 95 % against 90 %, moderate turbulence with mismatch 80 % against
  70 %; docs/results/robustness/development/README.md), anchored at the nearest sample of the
  whole library (`anchor` 'library', the ReplannerSettings default): on the development seeds
  0-99 it crosses more fields than the current segment alone (agile, light air: 91 against 83)
  and tracks a little worse (agile, moderate air: 4.64 m against 4.24 m; the same README).
  A flown re-plan also fires when the aircraft is 10 m off the plan (`deviation_replan`),
  chosen on the development seeds 0-99 only (docs/results/robustness/development/agile.md:
  the ground contacts): without it a plan clear of obstacles was kept while the aircraft fell
  35-88 m below it; at 10 m the six moderate and light cells cross 529 of 600 fields against
  526 with 0.2-0.9 m lower mean error in moderate air (part of that by construction: a flown
  re-plan puts the reference where the aircraft is), calm air unchanged; 15-30 m do less.
- `agile`: `reported` with Hybrid A*'s heuristic weight 6 instead of 2, the profile of the agile
  library (`profile_for`; `mi run --profile agile` with its library files). Chosen on the
  development seeds 0-99 only (docs/results/robustness/development/agile.md): its maneuvers last
  0.5-6.7 s against the gentle library's 1.6-14 s, so a plan to the same horizon is several
  edges deeper, and at weight 2 the search ran out of its budget where an escape existed
  (kinematic 79 of 100, 21 collisions after repeated failed re-plans); at weight 6 it passes
  94 of 100, with the FDM in moderate air 79 % against 68 %. The gentle library stays at 2
  (90-92 of 100 at weights 3-5 against 93 at 2).
- `montecarlo`: the Monte Carlo tally and the Fig. 6 pruning experiment (docs/results/pruning),
  which were run with the Replanner's defaults (t_h 2 s, 200 connections) and 30 us per call
  (35 us per call measured under load: the 50 ms search budget is ~1,700 calls, ~800
  expansions, below max_expansions 3,000).
"""

import dataclasses
import math
from dataclasses import dataclass

from mi_planner.errors import PlanningError
from mi_planner.hybrid_astar import SearchSettings
from mi_planner.interruption import REPLAN_FROM_FLOWN, ReplannerSettings
from mi_sensor.field import FieldSettings


@dataclass(frozen=True)
class FlightProfile:
    """How a flight is planned; decision_period and max_time [s] sim time, clock_tick [s] per
    clock call."""

    name: str = 'custom'
    replanner: ReplannerSettings = ReplannerSettings()
    search: SearchSettings = SearchSettings()
    field: FieldSettings = FieldSettings()
    decision_period: float = 0.1
    clock_tick: float = 3e-5
    max_time: float = 150.0

    def __post_init__(self) -> None:
        for name in ('decision_period', 'clock_tick', 'max_time'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise PlanningError(f'profile {self.name}: {name} must be finite and > 0 s, '
                                    f'got {value}')

    def planner_parameters(self) -> dict:
        """The planner node's ROS parameters of this profile (graph.yaml's `mi_planner`
        section and `mi run` set them): the Replanner's and the search's fields by name, plus
        step_period, clock_tick, field_length, field_width."""
        values = {**dataclasses.asdict(self.replanner), **dataclasses.asdict(self.search)}
        values.update(step_period=self.decision_period, clock_tick=self.clock_tick,
                      field_length=self.field.length, field_width=self.field.width)
        return values


REPORTED = FlightProfile(name='reported',
                         replanner=ReplannerSettings(t_h=1.0, max_connections=400,
                                                     replan_from=REPLAN_FROM_FLOWN,
                                                     deviation_replan=10.0),
                         clock_tick=50e-6)
AGILE = dataclasses.replace(REPORTED, name='agile',
                            search=dataclasses.replace(REPORTED.search, heuristic_weight=6.0))
MONTECARLO = FlightProfile(name='montecarlo', clock_tick=30e-6)
PROFILES = {p.name: p for p in (REPORTED, AGILE, MONTECARLO)}
LIBRARY_PROFILES = {'agile': AGILE}  # the reported profile of a primitive library by name


def profile_for(library: str) -> FlightProfile:
    """The reported profile of the primitive library named `library` (`reported` unless
    LIBRARY_PROFILES names another)."""
    return LIBRARY_PROFILES.get(library, REPORTED)


def profile_named(name: str) -> FlightProfile:
    """The named profile; PlanningError naming the known ones otherwise."""
    if name not in PROFILES:
        raise PlanningError(f'unknown flight profile {name!r} (known: {", ".join(PROFILES)})')
    return PROFILES[name]
