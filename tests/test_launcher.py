"""The process launcher: typed overrides, stop/kill/policy on plain processes, `mi launch` on the
real FDM and sensor nodes (YAML and overrides reach them, SIGTERM stops all, SIGKILL of the
launcher leaves no child, an early exit is reported and stops the rest).
"""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mi_bringup.graph_nodes import LaunchError, default_params_file
from mi_bringup.launcher import (
    GraphLaunch,
    Launcher,
    NodeExitedError,
    ProcessSpec,
    graph_processes,
    parameter_arguments,
    ros_parameter,
    with_parameters,
)
from mi_interfaces.msg import AircraftState


def _wait_for(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout} s waiting for {what}')
        time.sleep(0.02)


def _gone(pid: int) -> bool:
    """No such process, or a zombie waiting for its reaper (it runs no more)."""
    try:
        stat = Path(f'/proc/{pid}/stat').read_text()
    except FileNotFoundError:
        return True
    return stat.rsplit(')', 1)[1].split()[0] == 'Z'


def _children(pid: int) -> set[int]:
    text = Path(f'/proc/{pid}/task/{pid}/children').read_text()
    return {int(p) for p in text.split()}


def _sh(name: str, script: str) -> ProcessSpec:
    return ProcessSpec(name, ('/bin/sh', '-c', script))


# --- the argv of the graph ---


def _argv(*overrides: str, nodes=('fdm', 'sensor')) -> dict[str, tuple[str, ...]]:
    return {p.name: p.argv for p in graph_processes(GraphLaunch(nodes, '', overrides))}


def test_graph_argv_has_the_yaml_the_node_name_and_typed_overrides():
    argv = _argv('fdm.initial_altitude=80', 'fdm.max_steps=10.0', 'fdm.publish_clock=false',
                 'sensor.frame_id=true', 'sensor.field_file=my field.yaml')
    fdm = argv['fdm']
    assert Path(fdm[0]).name == 'mi_fdm_node' and os.access(fdm[0], os.X_OK)
    assert fdm[1:6] == ('--ros-args', '--params-file', str(default_params_file()), '-r',
                        '__node:=mi_fdm')
    # Each value takes the YAML's type: ROS rejects an int for a parameter declared as float.
    assert fdm[6:] == ('-p', 'initial_altitude:=80.0', '-p', 'max_steps:=10', '-p',
                       'publish_clock:=false')
    assert argv['sensor'][5:] == ('__node:=mi_sensor_node', '-p', "frame_id:='true'", '-p',
                                  "field_file:='my field.yaml'")
    assert list(argv) == ['fdm', 'sensor']
    assert _argv('fdm.lockstep_acks=[mi_sensor_node, mi_planner]', nodes=('fdm',))['fdm'][6:] \
        == ('-p', "lockstep_acks:=['mi_sensor_node', 'mi_planner']")
    assert list(_argv(nodes=('sensor', 'fdm'))) == ['fdm', 'sensor']  # the table's start order


def test_run_parameters_become_typed_ros_arguments():
    # one home for `-p name:=value` (mi run, mi replay-planner): a float stays a float
    assert ros_parameter('rate_hz', 100.0) == 'rate_hz:=100.0'
    assert ros_parameter('max_steps', 9000) == 'max_steps:=9000'
    assert ros_parameter('resume', True) == 'resume:=true'
    assert ros_parameter('output', "it's") == "output:='it''s'"
    assert ros_parameter('acks', ('a', 'b')) == "acks:=['a', 'b']"
    assert ros_parameter('coast_times', [1.0, 2.0]) == 'coast_times:=[1.0, 2.0]'
    assert parameter_arguments({'a': 1, 'b': 0.5}) == ['-p', 'a:=1', '-p', 'b:=0.5']
    spec = with_parameters(ProcessSpec('x', ('exe', '--ros-args')), {'t_h': 2.0})
    assert spec == ProcessSpec('x', ('exe', '--ros-args', '-p', 't_h:=2.0'))


@pytest.mark.parametrize(('overrides', 'nodes', 'message'), [
    (('fdm.rate_hz=fast',), ('fdm',), 'expected a number'),
    (('fdm.max_steps=1.5',), ('fdm',), 'expected an integer'),
    (('fdm.publish_clock=1',), ('fdm',), 'expected true or false'),
    (('fdm.lockstep_acks=mi_sensor_node',), ('fdm',), 'expected a YAML list'),
    (('fdm.rate=50.0',), ('fdm',), "no 'rate' for mi_fdm"),
    (('sensor.field_seed=3',), ('fdm',), 'not among the started nodes'),
    (('rate_hz=50.0',), ('fdm',), 'expected node.param=value'),
    ((), ('fdm', 'autopilot'), "unknown node 'autopilot'"),
    ((), (), 'no nodes selected'),
])
def test_bad_launch_requests_are_refused(overrides, nodes, message):
    with pytest.raises(LaunchError, match=message):
        graph_processes(GraphLaunch(nodes, '', overrides))


def test_mi_launch_errors_are_one_line_exit_2():
    done = subprocess.run([sys.executable, '-m', 'mi_bringup.cli', 'launch', '--nodes',
                           'fdm', '--set', 'fdm.rate_hz=fast'], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        'mi: error: --set fdm.rate_hz=fast: expected a number']


# --- process handling, on plain processes ---


def test_stop_kills_what_ignores_the_signal_and_what_a_child_left(tmp_path):
    launcher = Launcher([
        _sh('polite', 'echo up; exec sleep 60'),
        _sh('stubborn', "trap '' INT TERM; echo up; sleep 60; sleep 60"),
        _sh('forker', 'sleep 60 & echo $!; wait'),
    ], tmp_path, stop_timeout=2.0)  # ample for `sleep` to die of SIGINT on a loaded machine
    with launcher:
        # each child runs its script (a signal that lands between fork and exec is lost)
        for name in ('polite', 'stubborn'):
            _wait_for(lambda name=name: (tmp_path / f'{name}.log').read_text().strip(), 10,
                      f'{name} to start')
        _wait_for(lambda: (tmp_path / 'forker.log').read_text().strip(), 10, 'the forked pid')
        grandchild = int((tmp_path / 'forker.log').read_text())
        pids = [c.pid for c in launcher.children]
        assert launcher.poll() == [] and len(launcher.alive) == 3
        exits = {e.name: e for e in launcher.stop()}
    assert exits['polite'].returncode == -signal.SIGINT and not exits['polite'].killed
    assert exits['stubborn'].killed and exits['stubborn'].returncode == -signal.SIGKILL
    assert not any(e.early for e in exits.values())
    assert all(_gone(pid) for pid in [*pids, grandchild])
    assert launcher.stop() == []  # idempotent: each child is reported once


def test_early_exit_reported_with_log_tail_and_policy(tmp_path):
    for policy in ('stop', 'continue'):
        launcher = Launcher([_sh('dies', 'echo one; echo two >&2; exit 3'),
                             _sh('waits', 'exec sleep 60')], tmp_path / policy, on_exit=policy)
        with launcher:
            exits = []

            def collected(launcher=launcher, exits=exits):
                exits.extend(launcher.poll())
                return exits

            _wait_for(collected, 10, 'the early exit')
            early = exits[0]
            assert (early.name, early.returncode, early.early) == ('dies', 3, True)
            assert early.log_tail == ('one', 'two')
            assert early.describe() == f'dies (pid {early.pid}) exited early with status 3'
            if policy == 'stop':
                assert [(e.name, e.early) for e in exits[1:]] == [('waits', False)]
                assert launcher.alive == []
            else:
                assert [c.name for c in launcher.alive] == ['waits']
        assert launcher.alive == []


def test_respawn_starts_a_dead_process_again_at_most_max_respawns_times(tmp_path):
    events = []
    counter = tmp_path / 'starts'
    launcher = Launcher([
        # 'up' goes to the log before the start is counted, so a kill after the count never
        # lands between the two (it did once under load: 2 'up' in the log for 3 starts)
        ProcessSpec('flaky', ('/bin/sh', '-c', f'echo up; echo x >> {counter}; exec sleep 60'),
                    respawn=True, respawn_delay=0.2),
        ProcessSpec('fixed', ('/bin/sh', '-c', 'exec sleep 60')),  # respawn not allowed
    ], tmp_path / 'run', on_exit='respawn', max_respawns=2, on_event=events.append)
    with launcher:
        for round_ in (1, 2):
            flaky = launcher.children[0]
            _wait_for(lambda r=round_: counter.is_file() and len(counter.read_text().split())
                      >= r, 10, f'start {round_}')
            old = flaky.pid
            os.kill(old, signal.SIGKILL)
            exits = []
            _wait_for(lambda exits=exits: exits.extend(launcher.poll()) or exits, 10, 'the exit')
            assert exits[0].respawning and not exits[0].failed and exits[0].early
            assert exits[0].describe() == f'flaky (pid {old}) exited early, ended by signal ' \
                                          f'SIGKILL'
            assert launcher.respawn_pending and [c.name for c in launcher.alive] == ['fixed']
            _wait_for(lambda: launcher.poll() == [] and not launcher.respawn_pending, 10,
                      'the respawn')
            assert flaky.pid != old and not flaky.has_exited()
            assert events[-1] == (f'respawned flaky (pid {old} -> {flaky.pid}, {round_} of 2) '
                                  f'after it exited early, ended by signal SIGKILL')
        assert launcher.respawn_counts() == {'flaky': 2, 'fixed': 0}
        # the third death is past the limit: an early exit, and the others are stopped
        _wait_for(lambda: len(counter.read_text().split()) == 3, 10, 'the third start')
        os.kill(launcher.children[0].pid, signal.SIGKILL)
        with pytest.raises(NodeExitedError, match=r'flaky \(pid \d+\) exited early'):
            launcher.wait_until(lambda: False, timeout=10)
        assert launcher.alive == [] and not launcher.respawn_pending
    log = (tmp_path / 'run' / 'flaky.log').read_text()
    assert log.count('up\n') == 3 and log.count('started again') == 2
    # a process whose spec does not allow it is not respawned: an early exit as under 'stop'
    with Launcher([_sh('once', 'exit 5'), _sh('idle', 'exec sleep 60')], tmp_path / 'b',
                  on_exit='respawn') as launcher:
        with pytest.raises(NodeExitedError, match='once .* status 5'):
            launcher.wait_until(lambda: False, timeout=10)
        assert launcher.alive == []


def test_graph_nodes_may_be_respawned_with_the_table_delays():
    specs = graph_processes(GraphLaunch())
    assert [(s.name, s.respawn, s.respawn_delay) for s in specs] == [
        ('fdm', True, 0.5), ('sensor', True, 1.0), ('planner', True, 1.0),
        ('controller', True, 1.0)]


def test_wait_until_a_condition_or_an_early_exit(tmp_path):
    flag = tmp_path / 'flag'
    with Launcher([_sh('writer', f'touch {flag}; exec sleep 60')], tmp_path / 'a') as launcher:
        assert launcher.wait_until(flag.exists, timeout=10)
        assert not launcher.wait_until(lambda: False, timeout=0.1)
    with Launcher([_sh('crash', 'echo fatal: no field; exit 4'), _sh('idle', 'exec sleep 60')],
                  tmp_path / 'b') as launcher:
        expected = r'crash \(pid \d+\) exited early with status 4 \(log .*crash.log: fatal: no'
        with pytest.raises(NodeExitedError, match=expected):
            launcher.wait_until(lambda: False, timeout=10)
        assert launcher.alive == []  # the policy stopped the other one


# --- mi launch on the real nodes ---


def _started_pids(process, count: int) -> dict[str, int]:
    pattern = re.compile(r'^mi launch: started (\w+) \(pid (\d+)\)', re.M)

    def started() -> bool:
        if len(pattern.findall(process.stdout())) >= count:
            return True
        if process.returncode is not None:
            raise AssertionError(f'the launcher ended first\n{process.describe()}')
        return False

    _wait_for(started, 30, 'started lines')
    return {name: int(pid) for name, pid in pattern.findall(process.stdout())}


@pytest.mark.graph
def test_mi_launch_applies_yaml_and_overrides_and_stops_on_sigterm(graph, tmp_path):
    launcher = graph.start(graph.mi(
        'launch', '--nodes', 'fdm,sensor', '--log-dir', str(tmp_path / 'run'),
        '--set', 'fdm.pacing=lockstep', '--set', 'fdm.initial_altitude=80'), 'launcher')
    pids = _started_pids(launcher, 2)
    assert set(pids) == {'fdm', 'sensor'}
    assert set(pids.values()) == _children(launcher.pid)
    graph.wait_for_publishers('/aircraft/state')
    states = graph.collect('/aircraft/state', AircraftState)
    graph.wait_for_match(states)
    # Lockstep without a controller: state 0 is offered again and again, at the override.
    graph.spin_until(lambda: len(states) >= 1, 15, 'a state')
    first = states[0][0]
    assert first.step == 0 and first.position.z == 80.0
    graph.wait_for_publishers('/obstacles')  # the sensor is up too

    assert launcher.stop(timeout=15, sig=signal.SIGTERM) == 0
    out = launcher.stdout()
    for name, pid in pids.items():
        # Forwarded and obeyed: no SIGKILL needed. (The status is the node's: the FDM node may
        # exit 1 when the shutdown catches a timer callback mid-publish.)
        line = next(ln for ln in out.splitlines() if f'{name} (pid {pid}) stopped' in ln)
        assert 'SIGKILL' not in line and 'signal' not in line
        assert _gone(pid)
    assert 'Drift FDM at 100 Hz, pacing lockstep' in (tmp_path / 'run' / 'fdm.log').read_text()


@pytest.mark.graph
def test_sigkill_of_the_launcher_leaves_no_child(graph, tmp_path):
    launcher = graph.start(graph.mi('launch', '--nodes', 'fdm,sensor', '--log-dir',
                                    str(tmp_path / 'run')), 'launcher')
    pids = _started_pids(launcher, 2)
    graph.wait_for_publishers('/aircraft/state')
    graph.wait_for_publishers('/obstacles')
    launcher.kill()
    assert launcher.wait(10) == -signal.SIGKILL
    _wait_for(lambda: all(_gone(p) for p in pids.values()), 10, 'the children to die')


@pytest.mark.graph
def test_early_exit_is_reported_and_stops_the_others(graph, tmp_path):
    launcher = graph.start(graph.mi('launch', '--nodes', 'fdm,sensor', '--log-dir',
                                    str(tmp_path / 'run'), '--set', 'fdm.rate_hz=-1.0'),
                           'launcher')
    assert launcher.wait(60) == 1
    pids = _started_pids(launcher, 2)
    out = launcher.stdout()
    assert f'fdm (pid {pids["fdm"]}) exited early with status 1' in out
    assert 'rate_hz must be positive, got -1.0' in out  # from the last lines of its log
    assert f'sensor (pid {pids["sensor"]}) stopped' in out
    assert all(_gone(p) for p in pids.values())
