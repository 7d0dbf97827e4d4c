"""Four-node graph speed: real-time factor in lockstep, state-to-command latency in real time.

Lockstep: FDM, sensor, planner and controller as four processes (`mi run`'s parameters: acks
from sensor and planner, the planner on its counting clock) fly field seed 3 for --sim-seconds,
--runs times and then once more. The real-time factor (the best of the runs, and their median)
is measured with nothing else on the graph's topics: this process only takes the FDM's
`~/health` counters (about 1 per wall second), and a run's factor is the published-state count
over the receive time between the first counter past the 1st simulated second and the last one
before the end (start-up and shutdown excluded); beside it each node process's CPU time per
step over the same stretch (/proc/<pid>/stat). The last flight says where each step's wall
time goes, measured at this process's subscriber (rmw receive times): state k -> the
controller's command, on the decision states (the sensor and the planner act on every 10th
state, issue 16) also the sensor's and the planner's acks of k, and the last answer -> state
k+1 (the FDM's turnaround: its step plus the DDS hops). That observer takes every state,
command and ack (about 0.9 ms of CPU per step on the graph's two cores), so that flight is
slower; its own factor is printed beside the breakdown.

The observer subscribes raw (CDR bytes, no Python messages) and reads only the header stamp
(state k is stamped k x dt, a command or ack carries the stamp of the state it answers) and the
ack's node name: deserializing every message here took 0.6-0.8 ms of CPU per step more.

Real time: the FDM steps on its 100 Hz wall timer; the latency is the receive time of the
controller's command for state k minus the receive time of state k, both here (the controller's
work plus one DDS hop), over --realtime-seconds.

    .venv/bin/python bench/graph.py [--sim-seconds 40] [--runs 3] [--realtime-seconds 10]

Targets (issues 7 and 16): lockstep >= 10x real time; latency p99 <= 5 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import struct
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests'))

from support.graph import graph_session  # noqa: E402

from mi_bringup.run_commands import RATE_HZ, RunOptions, graph_specs  # noqa: E402
from mi_common.conversions import cdr_stamp_ns  # noqa: E402
from mi_sensor.field import field_from_seed  # noqa: E402

RTF_TARGET = 10.0
P99_TARGET = 5.0  # [ms]
SEED = 3


def _start(graph, options: RunOptions, observers: int) -> dict:
    """Start sensor, planner and controller (`mi run`'s parameters, no recorder), then the FDM
    once the controller and `observers` subscriptions of this process take the state and the
    sensor and the planner the decision states (in lockstep also once the planner and the
    controller take the acks); in lockstep the FDM also waits for all of them before its first
    step. Returns the processes by name."""
    listeners = 1 + observers
    others, fdm = graph_specs(options, field_from_seed(SEED), Path('/nonexistent'))
    waits = listeners + 2 if options.pacing == 'lockstep' else 0
    wait_for = {'wait_for_subscribers': waits,
                'wait_for_recorders': 0}  # no recorder: nobody takes the odometry
    argv = tuple(re.sub(r'^(\w+):=\d+$', lambda m: f'{m[1]}:={wait_for[m[1]]}', a)
                 if a.split(':=')[0] in wait_for else a for a in fdm[0].argv)
    processes = {spec.name: graph.start(spec.argv, spec.name) for spec in others
                 if spec.name != 'recorder'}
    graph.wait_for_subscribers('/aircraft/state', listeners, timeout=60)
    graph.wait_for_subscribers('/aircraft/decision_state', 2, timeout=60)
    if options.pacing == 'lockstep':
        graph.wait_for_subscribers('/lockstep/ack', 2, timeout=60)
    processes['fdm'] = graph.start(argv, 'fdm')
    return processes


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of a process so far (/proc/<pid>/stat)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _ack_node(cdr: bytes) -> str:
    """`node` of a serialized LockstepAck (header, then node, then step)."""
    offset = 12 + 4 + struct.unpack_from('<I', cdr, 12)[0]  # past header.frame_id
    offset += -offset % 4
    (length,) = struct.unpack_from('<I', cdr, offset)
    return cdr[offset + 4:offset + 3 + length].decode()


def _by_step(received, node: str | None = None) -> dict[int, int]:
    """step -> first receive time [ns] (of `node`'s acks when given), from raw messages."""
    dt_ns = round(1e9 / RATE_HZ)
    out: dict[int, int] = {}
    for cdr, ns in received:
        if node is None or _ack_node(cdr) == node:
            out.setdefault(cdr_stamp_ns(cdr) // dt_ns, ns)
    return out


def lockstep_rate(sim_seconds: float, log_dir: Path, run: int) -> float:
    """Real-time factor of one four-node lockstep flight, seen through the FDM's ~/health."""
    from std_msgs.msg import String

    from mi_common.ros_runtime import LATCHED

    options = RunOptions(field_seed=SEED, max_time=sim_seconds)
    last, first = options.max_steps, round(RATE_HZ)

    def published(msg: String) -> int:
        return json.loads(msg.data)['published'].get('aircraft/state', 0)

    with graph_session(log_dir / f'lockstep-rate-{run}') as graph:
        health = graph.collect('/mi_fdm/health', String, qos=LATCHED)
        processes = _start(graph, options, observers=0)
        graph.spin_until(lambda: bool(health) and published(health[-1][0]) >= first,
                         60, f'step {first}')
        cpu0 = {name: _cpu_seconds(p.pid) for name, p in processes.items()}
        steps0 = published(health[-1][0])
        graph.spin_until(lambda: bool(health) and published(health[-1][0]) >= last,
                         30 + 20 * sim_seconds, f'step {last}')
        cpu = {name: _cpu_seconds(p.pid) - cpu0[name] for name, p in processes.items()}
        cpu_steps = published(health[-1][0]) - steps0
    counts = [(published(msg), ns) for msg, ns in health if first <= published(msg) < last]
    if len(counts) < 2:
        raise SystemExit(f'lockstep: {len(counts)} health counters inside the run; '
                         'give a longer --sim-seconds')
    (steps0, ns0), (steps1, ns1) = counts[0], counts[-1]
    wall = (ns1 - ns0) * 1e-9
    rtf = (steps1 - steps0) / RATE_HZ / wall
    print(f'  run {run}: {steps1 - steps0} steps ({(steps1 - steps0) / RATE_HZ:.1f} s sim) in '
          f'{wall:.2f} s wall: {rtf:.2f}x, {1e3 / (rtf * RATE_HZ):.2f} ms/step; CPU per step: '
          + ', '.join(f'{name} {1e3 * seconds / cpu_steps:.2f} ms'
                      for name, seconds in sorted(cpu.items())))
    return rtf


def host_check() -> str:
    """How fast this host runs plain Python right now: the best of 3 runs of a fixed loop [ms].
    On a shared (virtual) machine it moves by tens of percent, and the graph's speed with it."""
    def loop() -> float:
        start = time.perf_counter()
        total = 0
        for i in range(1_000_000):
            total += i * i
        return time.perf_counter() - start
    best = min(loop() for _ in range(3))
    return f'host check: a 1e6-iteration Python loop in {1e3 * best:.0f} ms'


def lockstep(sim_seconds: float, runs: int, log_dir: Path) -> None:
    """The best and the median real-time factor of `runs` lockstep flights; the best against the
    target, as the other benches take the best of their repeats (a busy host only slows a run)."""
    print(f'lockstep, {runs} flights of {sim_seconds:g} s sim (load average before: '
          f'{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores):')
    rtfs = [lockstep_rate(sim_seconds, log_dir, run) for run in range(1, runs + 1)]
    best = max(rtfs)
    print(f'lockstep real-time factor: best {best:.2f}x, median {np.median(rtfs):.2f}x '
          f'(target >= {RTF_TARGET:g}x: {"met" if best >= RTF_TARGET else "NOT met"})')


def lockstep_breakdown(sim_seconds: float, log_dir: Path) -> None:
    """Where a lockstep step's wall time goes, from a raw observer of every state and answer."""
    from mi_interfaces.msg import AircraftState, ControlSurfaces, LockstepAck

    options = RunOptions(field_seed=SEED, max_time=sim_seconds)
    with graph_session(log_dir / 'lockstep-breakdown') as graph:
        states = graph.collect('/aircraft/state', AircraftState, raw=True)
        controls = graph.collect('/controls', ControlSurfaces, raw=True)
        acks = graph.collect('/lockstep/ack', LockstepAck, raw=True)
        _start(graph, options, observers=1)
        last, dt_ns = options.max_steps, round(1e9 / RATE_HZ)
        graph.spin_until(lambda: bool(states) and cdr_stamp_ns(states[-1][0]) >= last * dt_ns,
                         30 + 20 * sim_seconds, f'step {last}')
        graph.spin_for(0.3)
    state_at = _by_step(states)
    first = round(RATE_HZ)  # from the 1st simulated second on
    wall = (state_at[last] - state_at[first]) * 1e-9
    period = round(RATE_HZ * options.flight_profile().decision_period)
    command = _by_step(controls)
    acks = {'sensor ack': _by_step(acks, 'mi_sensor_node'),
            'planner ack': _by_step(acks, 'mi_planner')}
    print(f'  with a raw observer of every state, command and ack: '
          f'{(last - first) / RATE_HZ / wall:.2f}x; per step, from state k received there '
          f'(median / p99 / mean):')
    for title, decision in (('between decision states', False),
                            (f'decision states (every {period} steps)', True)):
        answers = {**(acks if decision else {}), 'controller command': command}
        steps = [k for k in range(first, last) if (k % period == 0) == decision
                 and all(k in a for a in answers.values()) and k + 1 in state_at]
        print(f'    {title}, {len(steps)} steps:')
        latest = np.zeros(len(steps))
        for name, at in answers.items():
            delay = np.array([(at[k] - state_at[k]) * 1e-6 for k in steps])
            latest = np.maximum(latest, delay)
            print(f'      {name:<20} {np.median(delay):6.2f} / {np.percentile(delay, 99):6.2f}'
                  f' / {delay.mean():6.2f} ms')
        turnaround = np.array([(state_at[k + 1] - state_at[k]) * 1e-6 for k in steps]) - latest
        print(f'      {"-> state k+1 (FDM)":<20} {np.median(turnaround):6.2f} / '
              f'{np.percentile(turnaround, 99):6.2f} / {turnaround.mean():6.2f} ms')


def realtime(seconds: float, log_dir: Path) -> None:
    from mi_interfaces.msg import AircraftState, ControlSurfaces

    options = RunOptions(field_seed=SEED, pacing='realtime', max_time=seconds + 5.0)
    with graph_session(log_dir / 'realtime') as graph:
        states = graph.collect('/aircraft/state', AircraftState, raw=True)
        controls = graph.collect('/controls', ControlSurfaces, raw=True)
        _start(graph, options, observers=1)
        graph.wait_for_match(states)
        graph.spin_until(lambda: bool(controls), 30, 'the first command')
        states.clear()
        controls.clear()
        graph.spin_for(seconds)
    state_at, command_at = _by_step(states), _by_step(controls)
    latency = np.array([(command_at[k] - state_at[k]) * 1e-6 for k in state_at
                        if k in command_at])
    p99 = np.percentile(latency, 99)
    print(f'realtime: {len(latency)} states answered of {len(state_at)}; state -> command '
          f'latency median {np.median(latency):.2f} ms, p99 {p99:.2f} ms, max '
          f'{latency.max():.2f} ms (target p99 <= {P99_TARGET:g} ms: '
          f'{"met" if p99 <= P99_TARGET else "NOT met"})')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sim-seconds', type=float, default=40.0)
    parser.add_argument('--runs', type=int, default=3,
                        help='lockstep flights for the real-time factor (their best and median)')
    parser.add_argument('--realtime-seconds', type=float, default=10.0)
    args = parser.parse_args()
    log_dir = Path(tempfile.mkdtemp(prefix='mi-bench-graph-'))
    print(f'logs in {log_dir}')
    print(f'{host_check()} (before)')
    lockstep(args.sim_seconds, args.runs, log_dir)
    lockstep_breakdown(args.sim_seconds, log_dir)
    realtime(args.realtime_seconds, log_dir)
    print(f'{host_check()} (after)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
