"""The FDM node on JSBSim (issue 17 point 3): the same topics, so the graph flies unchanged.

The four nodes fly a short field (300 m) in lockstep with `backend:=jsbsim` (the Drift
exported from DriftParams): the FDM publishes states, the planner a plan, the controller
commands that move the aircraft along the field. A file JSBSim cannot load, a missing one, an
unknown backend and an aircraft file without the jsbsim backend each stop the node's start with
one line of error and exit status 1, as other bad parameters do. The settings themselves (no
graph): the backend is part of a checkpoint's identity, and the factory builds both engines.
In-process (mi_lab.fdm_tracker.fly_fdm with the factory), JSBSim flies a field with a wall
across it as mi_fdm does: the same outcome, paths within centimetres.
"""

import numpy as np
import pytest
from support.flight import LATCHED

from mi_common.frames import enu_to_ned
from mi_fdm.backends import simulator_factory
from mi_fdm.errors import FdmError
from mi_fdm.fdm_node import FdmNodeSettings, flight_identity, validate
from mi_fdm.simulator import Simulator
from mi_interfaces.msg import AircraftState, MotionPlan
from mi_lab.fdm_tracker import fly_fdm
from mi_lab.harness import HarnessSettings
from mi_planner.clock import CountingClock
from mi_planner.connections import load_connections
from mi_planner.library import DEFAULT_CONNECTIONS, DEFAULT_LIBRARY, load_library
from mi_planner.profile import REPORTED
from mi_sensor.field import Field
from mi_sensor.geometry import Segment

FIELD_SEED = 7    # in-process: crossed in 13.0 s (seed 3: 14.4 s, 5 interruptions)
LENGTH = 300.0    # [m] a short field: the goal line at 300 m north
ALTITUDE = 50.0   # [m] the field's default start altitude
MAX_STEPS = 1600  # 16 s of sim time at 100 Hz: 350 m at 22 m/s


def test_settings_name_the_backend_and_refuse_a_bad_one():
    validate(FdmNodeSettings(backend='jsbsim', jsbsim_aircraft='drift.xml'))
    for bad, words in ((FdmNodeSettings(backend='gazebo'), 'backend must be one of'),
                       (FdmNodeSettings(jsbsim_aircraft='c172x.xml'), 'needs backend jsbsim')):
        with pytest.raises(FdmError, match=words):
            validate(bad)
    # a checkpoint of one engine is not resumed by the other
    assert flight_identity(FdmNodeSettings(backend='jsbsim')) != flight_identity(
        FdmNodeSettings())
    assert simulator_factory('mi_fdm') is Simulator
    assert type(simulator_factory('jsbsim')(dt=0.01)).__name__ == 'JsbsimSimulator'


@pytest.mark.slow
def test_fly_fdm_on_jsbsim_flies_as_mi_fdm():
    library = load_library(DEFAULT_LIBRARY)
    if not DEFAULT_CONNECTIONS.is_file():
        pytest.skip(f'{DEFAULT_CONNECTIONS} missing: run `make setup`')
    connections = load_connections(DEFAULT_CONNECTIONS, library.library_id)
    wall = Field(400.0, 400.0, 50.0, (Segment(0, 230.0, -150.0, 230.0, 60.0),))
    flights = [fly_fdm(wall, library, connections, REPORTED.replanner, REPORTED.search,
                       harness=HarnessSettings.of(REPORTED), clock=CountingClock(50e-6),
                       make_simulator=simulator_factory(backend))
               for backend in ('mi_fdm', 'jsbsim')]
    ours, jsbsim = (f.outcome for f in flights)
    assert ours.success and jsbsim.success and jsbsim.interruptions == ours.interruptions
    k = min(len(f.path) for f in flights)
    assert np.abs(flights[0].path[:k] - flights[1].path[:k]).max() < 0.05  # [m]
    assert jsbsim.mean_position_error == pytest.approx(ours.mean_position_error, abs=0.02)


@pytest.mark.graph
@pytest.mark.slow
def test_four_nodes_fly_a_short_field_on_jsbsim(graph):
    states = graph.collect('/aircraft/state', AircraftState)
    plans = graph.collect('/plan', MotionPlan, LATCHED)
    graph.start(graph.module('mi_sensor.sensor_node', '--ros-args', '-p',
                             f'field_seed:={FIELD_SEED}', '-p', f'length:={LENGTH}', '-p',
                             'lockstep_ack:=true'), 'sensor')
    planner = graph.start(graph.module('mi_planner.planner_node', '--ros-args', '-p',
                                       f'field_length:={LENGTH}', '-p', 'lockstep_ack:=true'),
                          'planner')
    controller = graph.start(graph.module('mi_controller.controller_node'), 'controller')
    graph.wait_for_publishers('/plan', timeout=60)  # the planner loads its libraries
    graph.wait_for_subscribers('/aircraft/state', count=2)  # controller, test
    graph.wait_for_subscribers('/aircraft/decision_state', count=2)  # sensor, planner
    fdm = graph.start(graph.module('mi_fdm.fdm_node', '--ros-args', '-p', 'backend:=jsbsim',
                                   '-p', 'pacing:=lockstep', '-p', f'initial_altitude:={ALTITUDE}',
                                   '-p', f'max_steps:={MAX_STEPS}', '-p',
                                   'lockstep_acks:=[mi_sensor_node,mi_planner]', '-p',
                                   'wait_for_subscribers:=4'), 'fdm')

    def north() -> float:
        return states[-1][0].position.y if states else 0.0  # ENU y = north

    graph.spin_until(lambda: north() >= LENGTH or fdm.returncode is not None, 240,
                     'the goal line of the short field')
    for process in (fdm, planner, controller):
        assert process.returncode is None, process.describe()
    assert 'on JSBSim (the exported Drift)' in fdm.stderr(), fdm.describe()
    assert plans, 'no plan was published'
    steps = [m.step for m, _ in states]
    assert steps[-1] > 1000 and np.all(np.diff(steps) >= 0)
    path = enu_to_ned(np.array([[m.position.x, m.position.y, m.position.z]
                                for m, _ in states]))
    assert np.all(-path[:, 2] > 10.0)  # flown, not fallen: well above the ground


@pytest.mark.graph
def test_fdm_node_refuses_what_jsbsim_cannot_fly_in_one_line(graph, tmp_path):
    broken = tmp_path / 'broken.xml'
    broken.write_text('<?xml version="1.0"?>\n<fdm_config name="broken">\n  <metrics>\n')
    starts = {
        'broken': (('backend:=jsbsim', f'jsbsim_aircraft:={broken}'),
                   'JSBSim cannot load this aircraft file'),
        'missing': (('backend:=jsbsim', f'jsbsim_aircraft:={tmp_path / "none.xml"}'),
                    'no such JSBSim aircraft file'),
        'unknown': (('backend:=gazebo',), 'backend must be one of'),
        'no_jsbsim': ((f'jsbsim_aircraft:={broken}',), 'needs backend jsbsim'),
    }
    processes = {}
    for name, (params, _) in starts.items():
        argv = ['--ros-args'] + [word for p in params for word in ('-p', p)]
        processes[name] = graph.start(graph.module('mi_fdm.fdm_node', *argv), name)
    for name, (_, words) in starts.items():
        process = processes[name]
        assert process.wait(60) == 1, process.describe()
        errors = [line for line in process.stderr().splitlines() if '[ERROR]' in line]
        assert len(errors) == 1 and 'cannot start' in errors[0], process.describe()
        assert words in errors[0], process.describe()
        assert 'Traceback' not in process.stderr()


def test_check_references_keeps_the_graph_section_of_summary_md(tmp_path):
    from mi_fdm.fdm_check import GRAPH_SECTION, _kept_section

    path = tmp_path / 'summary.md'
    assert _kept_section(path) == ''
    path.write_text(f'# checks\n\ntable\n\n{GRAPH_SECTION}\n\nours beside JSBSim\n')
    assert _kept_section(path) == f'\n{GRAPH_SECTION}\n\nours beside JSBSim\n'
    path.write_text('# checks only\n')
    assert _kept_section(path) == ''
