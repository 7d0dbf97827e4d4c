"""`mi run --compare-harness`: a recorded lockstep flight against its in-process twin.

The twin (mi_lab.graph_twin) is the harness with the FDM in the loop, flown with the run's
effective parameters (graph.yaml, then what `mi run` sets, then `--set`): the planner's
Replanner and search settings, start trim, wind, decision period and clock tick, the FDM's
start, air and Drift parameters. Up
to the end of the shorter flight, compared exactly: every plan (id, stamp, primitive ids), every
InterruptionEvent (stamp, success, plan ids, primitives, switch samples) and the aircraft
position at every FDM step (the bag's /aircraft/state against the twin's FDM, bit for bit: the
controller node's plan time and the MotionPlan's wrapped headings are what the twin's
FdmTracker computes, and every field on the way is a float64).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from mi_bringup.flight_report import FlightRecord, RecordedEvent
from mi_common.errors import MiError


def effective_parameters(run_parameters: dict[str, dict]) -> dict[str, dict]:
    """{node key: parameters}: graph.yaml's section, updated with the run's."""
    from mi_bringup.graph_nodes import GRAPH_NODES, default_params_file
    from mi_bringup.launcher import load_params, node_parameters

    params = load_params(default_params_file())
    return {n.key: {**node_parameters(params, n.name), **run_parameters.get(n.key, {})}
            for n in GRAPH_NODES}


def _settings(cls, values: dict):
    """A settings dataclass from the parameters of its field names (lists as tuples)."""
    return cls(**{f.name: tuple(v) if isinstance(v := values[f.name], list) else v
                  for f in dataclasses.fields(cls) if f.name in values})


def fly_harness(field, parameters: dict[str, dict], max_time: float):
    """The twin of a run of `field` with `parameters` (effective_parameters)."""
    from mi_common.fileio import package_path
    from mi_common.frames import enu_to_ned
    from mi_controller.controller import ControllerSettings
    from mi_fdm.fdm_node import FdmNodeSettings, air_settings, flown_params
    from mi_fdm.params import DRIFT, params_hash
    from mi_fdm.session import SessionSettings
    from mi_lab.graph_twin import fly_twin
    from mi_planner.connections import load_connections
    from mi_planner.hybrid_astar import SearchSettings
    from mi_planner.interruption import ReplannerSettings
    from mi_planner.library import DEFAULT_CONNECTIONS, DEFAULT_LIBRARY, load_library
    from mi_sensor.sensor import SensorSettings

    fdm, planner = parameters['fdm'], parameters['planner']
    start = (fdm['initial_north'], fdm['initial_east'], fdm['initial_heading'])
    if fdm['backend'] != 'mi_fdm' or any(start):
        raise MiError('--compare-harness flies the harness on mi_fdm from the field start (no '
                      'backend or start override)')
    node = _settings(FdmNodeSettings, fdm)
    library = load_library(package_path(planner['library_file']) if planner['library_file']
                           else DEFAULT_LIBRARY, fdm_hash=params_hash(DRIFT))
    replanner = _settings(ReplannerSettings, planner)
    connections = (load_connections(Path(planner['connections_file'] or DEFAULT_CONNECTIONS),
                                    library.library_id) if replanner.interruption else None)
    trims = {t.name: t.id for t in library.trims}
    return fly_twin(field, library, connections, replanner, _settings(SearchSettings, planner),
                    _settings(SensorSettings, parameters['sensor']),
                    trims[planner['start_trim']], _settings(SessionSettings, fdm),
                    planner['step_period'], planner['clock_tick'], max_time,
                    air_settings(node), node.air_seed, flown_params(node),
                    tuple(enu_to_ned(np.asarray(planner['wind'], float))),
                    _settings(ControllerSettings, parameters['controller']))


def event_of(decision) -> RecordedEvent:
    """The InterruptionEvent fields the planner node publishes for a harness Decision."""
    return RecordedEvent(decision.time, bool(decision.success), int(decision.plan_id_before),
                         int(decision.plan_id_after), int(decision.from_maneuver or 0),
                         int(decision.from_sample or 0), int(decision.to_maneuver or 0),
                         int(decision.to_sample or 0))


def first_difference(record: FlightRecord, twin) -> tuple[str | None, str]:
    """(the first difference in one line or None, what was compared) (module docstring)."""
    from mi_bringup.replay_node import plan_key

    end = twin.outcome.flight_time
    order = record.by_step()
    steps, path = record.steps[order], record.path[order]
    n = min(len(twin.path), int(np.searchsorted(steps, len(twin.path))))
    if not np.array_equal(steps[:n], np.arange(n)):
        return f'the bag misses states (steps {steps[:n][[0, -1]].tolist()})', ''
    graph_plans = [plan_key(p.plan_id, p.time, p.primitives) for p in record.plans
                   if p.time <= end + 1e-9]
    harness_plans = [plan_key(p.plan_id, p.start_time, [s.primitive_id for s in p.segments])
                     for p in twin.outcome.plans]
    graph_events = [e.key() for e in record.events if e.time <= end + 1e-9]
    harness_events = [event_of(d).key() for d in twin.outcome.decisions
                      if d.connections_tried > 0]
    compared = (f'{n} states, {len(harness_plans)} plans, {len(harness_events)} '
                f'interruption events to t = {end:.1f} s')
    for what, a, b in (('plan', graph_plans, harness_plans),
                       ('interruption event', graph_events, harness_events)):
        for k in range(max(len(a), len(b))):
            x, y = (a[k] if k < len(a) else None), (b[k] if k < len(b) else None)
            if x != y:
                return f'{what} #{k}: graph {x}, harness {y}', compared
    differs = np.flatnonzero(np.any(path[:n] != twin.path[:n], axis=1))
    if differs.size:
        k = int(differs[0])
        return (f'state {k}: graph {path[k].tolist()}, harness {twin.path[k].tolist()} (NED m, '
                f'{float(np.linalg.norm(path[k] - twin.path[k])):.3g} m apart)'), compared
    return None, compared
