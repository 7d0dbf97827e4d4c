"""`mi run` end to end: four node processes and a recorder fly a short field in lockstep.

The field is seed 3 cut to 300 m (bags/examples/seed3_300m.yaml): the wall at 177 m across the
first plan needs one maneuver interruption. One run (about 20 s) serves most tests; a second one
checks that a lockstep run is repeatable to the step, and the in-process harness (FDM in the
loop, same counting clock, the graph's start) is flown on the same field and must match it
bit for bit, as `mi run --compare-harness` on a second field, in wind, checks. A third run is
cut by Ctrl-C: status 130, a report of what was flown, no process left. In a fourth the FDM is
SIGKILLed at step 300: mi run respawns it and it resumes the flight from its checkpoint.
"""

import json
import os
import re
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from support.graph import graph_session

from mi_bringup.bag_io import project_typestore, read_info, read_messages
from mi_bringup.flight_report import load_flight
from mi_common.conversions import nanoseconds
from mi_sensor.field import load_field

pytestmark = [pytest.mark.graph, pytest.mark.slow]

FIELD = Path(__file__).resolve().parents[1] / 'bags' / 'examples' / 'seed3_300m.yaml'
MAX_TIME = 30.0  # [s] sim time; the field is crossed after about 12 s
EVERY_TOPIC = ('/aircraft/state', '/aircraft/decision_state', '/aircraft/odom', '/clock',
               '/controls', '/tracking_error', '/lockstep/ack', '/plan', '/plan/path',
               '/plan/markers', '/interruptions', '/obstacles', '/obstacles/markers',
               '/fdm/status', '/tf', '/aircraft/marker')


def _flown_path(record) -> np.ndarray:
    """The recorded positions by step, one per step (a re-offered state 0 once)."""
    return record.path[record.by_step()]


def _mi_run(graph, bags: Path, name: str):
    process = graph.run(graph.mi('run', '--field', str(FIELD), '--bags-dir', str(bags),
                                 '--max-time', str(MAX_TIME), '--name', name), name, 240)
    out = process.stdout()
    match = re.search(r'^mi run: bag: +(\S+)$', out, re.MULTILINE)
    bag = Path(match.group(1)) if match else None
    return process, out, bag


def _other_processes_in_domain(domain_id: int) -> list[str]:
    """Processes (other than this one) started with ROS_DOMAIN_ID=domain_id."""
    found = []
    marker = f'ROS_DOMAIN_ID={domain_id}'.encode()
    for pid in filter(str.isdigit, os.listdir('/proc')):
        if int(pid) == os.getpid():
            continue
        try:
            environ = Path(f'/proc/{pid}/environ').read_bytes().split(b'\0')
            cmdline = Path(f'/proc/{pid}/cmdline').read_bytes().replace(b'\0', b' ')
        except OSError:
            continue
        if marker in environ:
            found.append(f'{pid}: {cmdline.decode(errors="replace")}')
    return found


@pytest.fixture(scope='module')
def flight(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('run')
    with graph_session(tmp / 'logs') as graph:
        process, out, bag = _mi_run(graph, tmp / 'bags', 'first')
        left = _other_processes_in_domain(graph.domain_id)
        yield {'graph': graph, 'process': process, 'out': out, 'bag': bag, 'left': left,
               'tmp': tmp}


def test_mi_run_exits_0_and_prints_the_outcome_and_paths(flight):
    process, out, bag = flight['process'], flight['out'], flight['bag']
    assert process.returncode == 0, process.describe()
    assert 'crossed: yes' in out
    assert re.search(r'interruptions 1;', out), out
    assert re.search(r'mean tracking error \d+\.\d\d m', out)
    assert bag is not None and (bag / 'metadata.yaml').is_file()
    assert bag.parent.parent == flight['tmp'] / 'bags'  # a new directory under --bags-dir
    png = bag.parent / 'flight.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert f'png:     {png}' in out
    assert (bag.parent / 'summary.md').read_text().startswith('# Flight ')


def test_the_readme_quotes_the_outcome_this_flight_prints(flight):
    """The README's example output is this code's (issue 16 point 7): its outcome lines are
    the ones this run printed (lockstep is deterministic; paths, domain and wall time aside)."""
    readme = (Path(__file__).resolve().parents[1] / 'README.md').read_text()
    block = readme.split('<!-- mi-run-example')[1].split('```text\n')[1].split('```')[0]
    quoted = [line for line in block.splitlines() if line.startswith('mi run: crossed')]
    printed = [line for line in flight['out'].splitlines() if line.startswith('mi run: crossed')]
    assert len(quoted) == 2 and quoted == printed


def test_no_process_is_left_after_the_run(flight):
    assert flight['left'] == []


def test_the_bag_holds_every_topic_with_the_expected_counts(flight):
    bag = flight['bag']
    counts = {t.name: t.count for t in read_info(bag).topics}
    assert set(EVERY_TOPIC) <= set(counts), set(EVERY_TOPIC) - set(counts)
    record = load_flight(bag)
    # every state the FDM integrated, from step 0, none lost and none twice but state 0 (the
    # FDM re-offers it until every node has answered it)
    steps = np.sort(record.steps)
    assert np.array_equal(np.unique(steps), np.arange(steps[-1] + 1))
    assert np.all(steps[1:][np.diff(steps) == 0] == 0)
    states = steps[-1] + 1
    # the FDM publishes state k, then its odometry: a stop can fall between the two
    # and its /tf: map -> base_link at the odometry's pose
    store = project_typestore()
    odometry, transforms = {}, {}
    for topic, msgtype, _, data in read_messages(bag, ['/aircraft/odom', '/tf']):
        msg = store.deserialize_cdr(data, msgtype)
        if topic == '/tf':
            (msg,) = msg.transforms
            assert (msg.header.frame_id, msg.child_frame_id) == ('map', 'base_link')
            p, q = msg.transform.translation, msg.transform.rotation
            transforms[nanoseconds(msg.header.stamp)] = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
        else:
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            odometry[nanoseconds(msg.header.stamp)] = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
    every = ({k * 10**7 for k in range(states)}, {k * 10**7 for k in range(states - 1)})
    assert set(odometry) in every and set(transforms) in every
    assert all(transforms[t] == odometry[t] for t in set(transforms) & set(odometry))
    assert len(set(odometry).symmetric_difference(transforms)) <= 1  # a stop in between
    # the Drift drawn in base_link, latched, for RViz and Foxglove
    (marker,) = [store.deserialize_cdr(data, msgtype)
                 for _, msgtype, _, data in read_messages(bag, ['/aircraft/marker'])]
    assert marker.header.frame_id == 'base_link' and marker.frame_locked
    assert len(marker.points) % 3 == 0 and max(abs(p.y) for p in marker.points) == 0.435
    # the controller answered and the sensor and planner acknowledged every state but the last
    # ones in flight when the FDM was stopped
    # (a re-offered state 0 may be answered more than once)
    answered = {topic: [] for topic in ('/controls', '/lockstep/ack',
                                        '/aircraft/decision_state')}
    for topic, msgtype, _, data in read_messages(bag, answered):
        msg = store.deserialize_cdr(data, msgtype)
        answered[topic].append((msg.step, getattr(msg, 'node', '')))
    assert set(range(states - 2)) <= {k for k, _ in answered['/controls']}
    for node in ('mi_sensor_node', 'mi_planner'):  # on the decision states only (0.1 s)
        acked = {k for k, n in answered['/lockstep/ack'] if n == node}
        assert set(range(0, states - 2, 10)) <= acked <= set(range(0, states, 10))
    # the decision states went out on their own topic too, each once but a re-offered state 0
    # (a stop may fall between)
    decided = [k for k, _ in answered['/aircraft/decision_state']]
    assert set(range(0, states - 1, 10)) <= set(decided) <= set(range(0, states, 10))
    assert len([k for k in decided if k]) == len(set(decided) - {0})
    assert counts['/tracking_error'] == counts['/controls']
    # sim time everywhere: state k is stamped k x 10 ms, the nodes' stamps follow /clock
    np.testing.assert_allclose(record.times[np.argsort(record.steps)], steps * 0.01, atol=1e-9)
    sim_end = steps[-1] * 0.01 + 1e-9
    assert all(0.0 <= p.time <= sim_end for p in record.plans)
    assert all(0.0 <= e.time <= sim_end for e in record.events)
    for topic in ('/obstacles', '/obstacles/markers', '/plan/path'):
        for _, msgtype, _, data in read_messages(bag, [topic]):
            msg = store.deserialize_cdr(data, msgtype)
            stamp = msg.markers[0].header.stamp if topic.endswith('markers') else msg.header.stamp
            assert stamp.sec + stamp.nanosec * 1e-9 <= sim_end, topic
    # /clock: the sim time of every 10th step (graph.yaml clock_period), none left out; it
    # announces step k just before state k, so a stop between the two leaves one step more
    clock_steps = set()
    for _, msgtype, _, data in read_messages(bag, ['/clock']):
        stamp = store.deserialize_cdr(data, msgtype).clock
        clock_steps.add(round((stamp.sec * 10**9 + stamp.nanosec) / 10**7))
    assert set(range(0, steps[-1] + 1, 10)) <= clock_steps <= set(range(0, steps[-1] + 2, 10))
    # every plan the planner published (its log names each) is in the bag, once, in order
    planner_log = (bag.parent / 'logs' / 'planner.log').read_text()
    published = [int(n) for n in re.findall(r': plan (\d+) \(', planner_log)]
    assert [p.plan_id for p in record.plans] == published == list(range(1, len(published) + 1))
    assert counts['/plan/path'] == counts['/plan/markers'] == counts['/plan'] == len(published)
    assert [e.success for e in record.events].count(True) == 1


def test_the_outcome_matches_the_bag_and_the_true_field(flight):
    bag = flight['bag']
    outcome = json.loads((bag.parent / 'summary.json').read_text())['outcome']
    field = load_field(FIELD)
    record = load_flight(bag)
    assert outcome['crossed'] and outcome['collided_with'] == []
    end = outcome['end_step']
    path = _flown_path(record)[:end + 1]
    # the first state past the goal line ends the flight, and nothing was hit before it
    assert path[-1, 0] >= field.length > path[-2, 0]
    assert field.obstacle_set().first_collision(path, 0.0) is None
    assert outcome['distance'] == pytest.approx(
        np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    # mean tracking error: by hand from the message vectors up to the end
    store = project_typestore()
    norms = {}  # per answered state (a re-offered state 0 may be answered twice, alike)
    for _, msgtype, _, data in read_messages(bag, ['/tracking_error']):
        msg = store.deserialize_cdr(data, msgtype)
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if t <= end / 100.0 + 1e-9:
            e = msg.position_error
            norms[t] = np.sqrt(e.x ** 2 + e.y ** 2 + e.z ** 2)
    assert len(norms) == end + 1
    assert outcome['mean_tracking_error'] == pytest.approx(np.mean(list(norms.values())),
                                                           rel=1e-9)
    assert outcome['mean_tracking_error'] < 2.0  # [m] the controller tracks the plans


def test_a_lockstep_run_repeats_to_the_step(flight):
    graph = flight['graph']
    process, _, bag = _mi_run(graph, flight['tmp'] / 'bags', 'second')
    assert process.returncode == 0, process.describe()
    first = json.loads((flight['bag'].parent / 'summary.json').read_text())['outcome']
    second = json.loads((bag.parent / 'summary.json').read_text())['outcome']
    assert second == first
    a, b = load_flight(flight['bag']), load_flight(bag)
    assert [p.primitives for p in a.plans] == [p.primitives for p in b.plans]
    n = first['end_step'] + 1
    assert np.array_equal(_flown_path(a)[:n], _flown_path(b)[:n])


def test_the_graph_flies_exactly_as_the_in_process_harness(flight):
    """Issue 16 point 1: the harness flown from the graph's start with the run's parameters
    makes the same plans and interruption and flies the same states, bit for bit."""
    from mi_bringup.harness_compare import effective_parameters, first_difference, fly_harness
    from mi_bringup.run_commands import RunOptions, node_parameters

    field = load_field(FIELD)
    options = RunOptions(field_file=str(FIELD), max_time=MAX_TIME)
    twin = fly_harness(field, effective_parameters(node_parameters(options, field)), MAX_TIME)
    difference, compared = first_difference(load_flight(flight['bag']), twin)
    assert difference is None, difference
    assert twin.outcome.success and twin.outcome.interruptions == 1, compared


def test_mi_run_compare_harness_on_a_second_seed_in_wind(tmp_path):
    """`mi run --compare-harness` on a generated field, a few seconds, in wind and light
    turbulence with a perturbed Drift, the controller in its moving-air tuning: exit 0,
    identical."""
    with graph_session(tmp_path / 'logs') as graph:
        process = graph.run(graph.mi('run', '--field-seed', '7', '--max-time', '3',
                                     '--wind', '2,-3,0', '--turbulence', 'light',
                                     '--air-seed', '5', '--mismatch-seed', '2',
                                     '--controller', 'moving-air',
                                     '--bags-dir', str(tmp_path / 'bags'),
                                     '--compare-harness'), 'compare', 240)
    assert process.returncode == 0, process.describe()
    line = [x for x in process.stdout().splitlines() if x.startswith('mi run: harness:')]
    assert len(line) == 1 and line[0].startswith('mi run: harness: identical (301 states'), line


def test_ctrl_c_stops_every_process_and_reports_what_was_flown(tmp_path):
    from mi_interfaces.msg import AircraftState

    with graph_session(tmp_path / 'logs') as graph:
        states = graph.collect('/aircraft/state', AircraftState)
        process = graph.start(graph.mi('run', '--field', str(FIELD), '--bags-dir',
                                       str(tmp_path / 'bags'), '--max-time', str(MAX_TIME)),
                              'mi-run')
        graph.spin_until(lambda: len(states) >= 200, 120, '200 states')
        process.send_signal(signal.SIGINT)
        assert process.wait(60) == 130, process.describe()
        out = process.stdout()
        assert 'crossed: no' in out and 'did not cross (stopped)' in out
        assert re.search(r'^mi run: png: +\S+flight\.png$', out, re.MULTILINE)
        assert _other_processes_in_domain(graph.domain_id) == []


def test_a_killed_node_is_respawned_and_the_fdm_resumes_its_flight(tmp_path):
    # mi run respawns by default; the FDM comes back from its checkpoint in the run directory
    with graph_session(tmp_path / 'logs') as graph:
        process = graph.start(graph.mi('run', '--field', str(FIELD), '--bags-dir',
                                       str(tmp_path / 'bags'), '--max-time', str(MAX_TIME)),
                              'mi-run')
        deadline = time.monotonic() + 180
        while True:  # until the FDM's checkpoint (written before each state) is at step 300
            dirs = list((tmp_path / 'bags').glob('*/ros_domain_id'))
            run_dir = dirs[0].parent if dirs else None
            if run_dir is not None and _checkpoint_step(run_dir) >= 300:
                break
            assert time.monotonic() < deadline and process.returncode is None, \
                process.describe()
            time.sleep(0.02)
        fdm = _child(process.pid, 'mi_fdm_node')
        os.kill(fdm, signal.SIGKILL)
        assert process.wait(240) == 0, process.describe()
        out = process.stdout()
        assert re.search(rf'^mi run: respawned fdm \(pid {fdm} -> \d+, 1 of 3\) after it exited '
                         r'early, ended by signal SIGKILL$', out, re.MULTILINE), out
        assert 'crossed: yes' in out
        summary = json.loads((run_dir / 'summary.json').read_text())
        assert summary['run']['respawns'] == {'fdm': 1, 'sensor': 0, 'planner': 0,
                                              'controller': 0}
        assert 'resumed from checkpoint' in (run_dir / 'logs' / 'fdm.log').read_text()
        steps = np.sort(np.unique(load_flight(run_dir / 'bag').steps))
        assert np.array_equal(steps, np.arange(steps[-1] + 1))  # the numbering went on
        assert _other_processes_in_domain(graph.domain_id) == []


def _checkpoint_step(run_dir: Path) -> int:
    """The step of the FDM's checkpoint in the run directory (-1 before the first)."""
    for path in (run_dir / 'fdm.checkpoint', run_dir / 'fdm.checkpoint.new'):
        try:
            match = re.search(rb'"step":(\d+)', path.read_bytes())
        except OSError:
            continue
        if match:
            return int(match.group(1))
    return -1


def _child(parent: int, executable: str) -> int:
    for pid in Path(f'/proc/{parent}/task/{parent}/children').read_text().split():
        argv = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
        if any(Path(a.decode()).name == executable for a in argv[:2]):
            return int(pid)
    raise AssertionError(f'no {executable} among the children of {parent}')
