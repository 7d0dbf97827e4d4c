"""Run isolation (issue 16 point 3): two `mi run`s at once on one machine, neither with
ROS_DOMAIN_ID set, each take a free domain of their own and fly exactly their solo run (same
outcome, same bag counts); `mi topic echo --run DIR` attaches to a live run's domain.

Short flights: the 300 m field of seed 3 (bags/examples/seed3_300m.yaml) for 5 s of sim time.
In lockstep such a flight lasts well under a second of wall time after its start-up, too short to
attach to reliably, so `mi topic echo --run` attaches to a third run beside them, paced in real
time over a long field (LIVE_FIELD) and stopped with Ctrl-C (SIGINT) once the echo has returned.
On the 300 m field that run crossed after about 15 s of flight, and under load (two runs
starting beside it) the echo's own start-up took 32-37 s: its participant came up after the
whole live graph had gone (2 of 2 timed trials, 2026-12-22, "no publisher of /obstacles appeared
within 60 s"), which may be what the workarounds below were answering. The live run and the
echo use subnet discovery: with localhost discovery an attaching process was not always
discovered (2 of 2 CI rehearsals with the rest of the suite beside it, 0 of 4 alone). They use
UDP only: after the suite's SIGKILLs of node processes the echo found no publisher in a leased
domain in every full-suite rehearsal (never in this file alone), which was put down to Fast DDS
shared-memory ports left behind by killed processes (tests/support/graph.py's leases go round
the ids for the same reason); on 2026-12-22 a localhost echo found each node's publisher 46 of
46 times beside a realtime run, also after SIGKILLs of whole graphs in its domain.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mi_bringup.domains import (
    DOMAIN_IDS,
    DomainLease,
    attach,
    read_domain_file,
    run_domain,
    write_domain_file,
)

FIELD = Path(__file__).resolve().parents[1] / 'bags' / 'examples' / 'seed3_300m.yaml'
MAX_TIME = 5.0  # [s] sim time
LIVE_TIME = 180.0  # [s] sim time = wall time: the most the real-time run flies before its SIGINT
LIVE_FIELD = """format: mi_obstacle_field
version: 1
length: 3000.0
width: 400.0
start_altitude: 50.0
seed: null
obstacles:
- {type: circle, id: 0, cx: 2900.0, cy: 150.0, radius: 5.0}
"""  # about 136 s of flight: still flying when the echo comes up
# published once a wall second, so their counts follow the machine's speed, not the flight
WALL_TIMED = ('/mi_fdm/health', '/mi_sensor_node/health', '/mi_planner/health',
              '/mi_controller/health', '/rosout', '/parameter_events')


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ, PYTHONUNBUFFERED='1', **extra)
    for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE'):
        env.pop(key, None)
    return env


LIVE_ENV = _env(FASTDDS_BUILTIN_TRANSPORTS='UDPv4')


def _mi(*args: str) -> list[str]:
    return [sys.executable, '-m', 'mi_bringup.cli', *args]


def _start_run(bags: Path, name: str, *options: str, field: Path = FIELD,
               max_time: float = MAX_TIME, env: dict | None = None) -> subprocess.Popen:
    """`mi run` of `field` for `max_time` [s] (lockstep unless `options` say otherwise)."""
    return subprocess.Popen(_mi('run', '--field', str(field), '--bags-dir', str(bags),
                                '--max-time', str(max_time), '--name', name, *options),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env or _env())


def _summary(process: subprocess.Popen, status: int = 0) -> tuple[str, Path, dict]:
    """A finished `mi run`'s output, summary.json path and summary (exit `status` asserted)."""
    out, _ = process.communicate(timeout=180)
    assert process.returncode == status, out
    match = re.search(r'^mi run: summary: \S+ \((\S+)\)$', out, re.MULTILINE)
    assert match, out
    path = Path(match.group(1))
    return out, path, json.loads(path.read_text())


def _finish(process: subprocess.Popen) -> tuple[str, tuple, dict]:
    out, path, summary = _summary(process)
    return out, _flown(summary, path), summary


def _flown(summary: dict, summary_path: Path) -> tuple[dict, dict]:
    """The outcome and the bag's message counts, a message the lockstep start may send twice
    (state 0, its /clock, odometry and /tf are offered again until every node has answered, and
    answered again) once."""
    from mi_bringup.bag_io import project_typestore, read_messages

    counts = {t: n for t, n in summary['run']['bag_counts'].items() if t not in WALL_TIMED}
    store = project_typestore()
    keys = {'/aircraft/state': set(), '/aircraft/decision_state': set(), '/aircraft/odom': set(),
            '/tf': set(), '/clock': set(), '/controls': set(), '/tracking_error': set(),
            '/lockstep/ack': set()}
    for topic, msgtype, _, data in read_messages(summary_path.parent / 'bag', keys):
        msg = store.deserialize_cdr(data, msgtype)
        stamped = (msg.clock if topic == '/clock' else
                   msg.transforms[0].header.stamp if topic == '/tf' else msg.header.stamp)
        stamp = stamped.sec * 10**9 + stamped.nanosec
        keys[topic].add((getattr(msg, 'node', ''), stamp))
    counts.update({topic: len(seen) for topic, seen in keys.items()})
    return summary['outcome'], counts


def test_a_lease_is_exclusive_and_a_user_domain_is_kept(tmp_path):
    first, second = DomainLease(), DomainLease()
    try:
        assert first.domain_id != second.domain_id
        assert first.domain_id in DOMAIN_IDS and second.domain_id in DOMAIN_IDS
    finally:
        first.release()
        second.release()
    again = DomainLease()  # the released ids are free, but a process goes round
    again.release()
    assert again.domain_id not in (first.domain_id, second.domain_id)
    env = {'ROS_DOMAIN_ID': '42'}
    with run_domain('subnet', env) as domain:
        assert (domain.domain_id, domain.leased) == (42, False)
        assert env == {'ROS_DOMAIN_ID': '42', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}
    assert env == {'ROS_DOMAIN_ID': '42'}
    env = {}
    with run_domain('localhost', env) as domain:
        assert domain.leased and env['ROS_DOMAIN_ID'] == str(domain.domain_id)
        assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
        write_domain_file(tmp_path, domain.domain_id)
    assert env == {}
    (tmp_path / 'bag').mkdir()
    assert read_domain_file(tmp_path / 'bag') == domain.domain_id
    attached = {}
    assert attach(tmp_path, attached) == domain.domain_id
    assert attached == {'ROS_DOMAIN_ID': str(domain.domain_id)}
    write_domain_file(tmp_path, domain.domain_id, 'localhost')  # the run's discovery range too
    assert attach(tmp_path / 'bag', attached) == domain.domain_id
    assert attached == {'ROS_DOMAIN_ID': str(domain.domain_id),
                        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}


@pytest.mark.graph
@pytest.mark.slow
def test_two_runs_at_once_each_fly_their_solo_run(tmp_path):
    solo_out, solo, _ = _finish(_start_run(tmp_path / 'solo', 'solo'))
    assert re.search(r'^mi run: ROS_DOMAIN_ID \d+ \(a free one, leased\), discovery localhost$',
                     solo_out, re.MULTILINE), solo_out
    live_field = tmp_path / 'live_field.yaml'
    live_field.write_text(LIVE_FIELD)
    live = _start_run(tmp_path / 'live', 'live', '--pacing', 'realtime', '--discovery',
                      'subnet', field=live_field, max_time=LIVE_TIME, env=LIVE_ENV)
    runs = [_start_run(tmp_path / name, name) for name in ('a', 'b')]
    echo = None
    try:
        # attach to the live run's domain while it flies (its run directory names it at once)
        deadline = time.monotonic() + 60
        while not list((tmp_path / 'live').glob('*/ros_domain_id')):
            assert time.monotonic() < deadline and live.poll() is None, 'no run directory'
            time.sleep(0.05)
        run_dir = next((tmp_path / 'live').glob('*/ros_domain_id')).parent
        echo = subprocess.Popen(_mi('topic', 'echo', '/obstacles', '--once', '--wait', '60',
                                    '--run', str(run_dir)), stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, env=LIVE_ENV)
        results = [_finish(run) for run in runs]
        echoed, _ = echo.communicate(timeout=180)
        live.send_signal(signal.SIGINT)  # flown long enough: `mi run` reports what was flown
        live_summary = _summary(live, status=130)[2]
    finally:
        for process in [live, *runs, echo]:
            if process is not None and process.poll() is None:
                process.kill()
    domains = [summary['run']['ros_domain_id'] for _, _, summary in results]
    assert len({*domains, live_summary['run']['ros_domain_id']}) == 3
    assert int((run_dir / 'ros_domain_id').read_text()) == live_summary['run']['ros_domain_id']
    for out, flown, summary in results:
        assert f'ROS_DOMAIN_ID {summary["run"]["ros_domain_id"]} (a free one' in out
        assert summary['run']['ros_domain_leased'] is True
        assert flown == solo
    assert echo.returncode == 0 and 'obstacles:' in echoed, echoed
