"""The in-process twin of a lockstep `mi run` flight: the harness flown as the graph starts.

Since the decision period (issue 16) the four-node graph in lockstep does what `harness.fly` does
with `FdmTracker`: the sensor senses on the decision states (every `decision_period`, the
harness's dt), the planner decides on those states with that state's map and its budgets on the
counting clock, the controller flies a plan decided on state k from step k on. The twin starts
the harness where the graph starts: the FDM node's start (mi_fdm.session.FlightSession: level
trim at its initial airspeed and altitude, not the library's trim, in wind relative to the air
mass), the planner node's start trim, the same Replanner and search settings, the wind the
planner knows, the controller node's settings; the FDM flies the node's air (mi_fdm.air, the
same turbulence stream: seeded alike at the same 10 ms step) and Drift parameters (nominal or
perturbed). `mi run --compare-harness` compares the two. World frame NED [m].
"""

import functools
from dataclasses import dataclass

import numpy as np

from mi_controller.controller import DEFAULT_SETTINGS, ControllerSettings
from mi_fdm.air import Air, AirSettings
from mi_fdm.params import DriftParams
from mi_fdm.session import FlightSession, SessionSettings
from mi_fdm.simulator import Simulator
from mi_lab.fdm_tracker import FdmTracker
from mi_lab.harness import HarnessSettings, Outcome, fly
from mi_planner.clock import CountingClock
from mi_planner.connections import ConnectionLibrary
from mi_planner.hybrid_astar import SearchSettings
from mi_planner.interruption import ReplannerSettings
from mi_planner.library import Library
from mi_sensor.field import Field
from mi_sensor.sensor import SensorSettings


@dataclass(frozen=True)
class TwinFlight:
    """The harness Outcome and the FDM's path (K, 3) NED [m] at every FDM step (row k: step k)."""

    outcome: Outcome
    path: np.ndarray


def fly_twin(field: Field, library: Library, connections: ConnectionLibrary | None,
             replanner: ReplannerSettings, search: SearchSettings, sensor: SensorSettings,
             start_trim: int, fdm: SessionSettings, decision_period: float,
             clock_tick: float, max_time: float, air: AirSettings, air_seed: int,
             params: DriftParams, wind: tuple[float, float, float],
             controller: ControllerSettings = DEFAULT_SETTINGS) -> TwinFlight:
    """Fly the harness as the graph flies `field` (module docstring): the FDM starts as a
    FlightSession of `fdm` does, flies `params` in `air` (turbulence stream `air_seed`), the
    first plan in trim id `start_trim`, the planner plans in `wind` (NED [m/s]);
    `decision_period` [s], `clock_tick` [s per call] and `max_time` [s] as the planner node's
    step_period, clock_tick and the run's limit; `controller` the controller node's settings."""
    def make_simulator(**kwargs) -> Simulator:
        dt = kwargs['dt']
        return Simulator(**kwargs, air=None if air.calm else Air.from_seed(air, dt, air_seed))

    session = FlightSession(fdm, functools.partial(make_simulator, params=params))
    tracker = FdmTracker(session.sim.state, session.sim.controls, controller, params=params,
                         make_simulator=make_simulator)
    outcome = fly(field, library, connections, replanner, search, sensor,
                  HarnessSettings(dt=decision_period, max_time=max_time), tracker,
                  CountingClock(clock_tick), wind=wind, start_trim=start_trim)
    return TwinFlight(outcome, tracker.path)
