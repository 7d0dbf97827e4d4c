"""The four-node graph flying a field in lockstep, with restarts, health counters and RSS.

Used by tests/test_reliability.py and bench/soak.py::

    flight = FourNodeFlight(graph, field_seed=3, max_steps=6000)
    flight.start()                       # sensor, planner, controller, then the FDM
    flight.spin_until_step(1200)
    flight.restart('planner')            # SIGKILL, then the same node started again
    health = flight.health('planner')    # the node's ~/health counters (dict)

`run_soak` flies a long field with a bag recorder and samples each node's RSS.

Lockstep waits for the controller and the sensor's and planner's acks; `lockstep_timeout` is
short (50 ms) so that a killed node costs little wall time while it restarts.
"""

from __future__ import annotations

import json
import math
import signal
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from mi_common.ros_runtime import LATCHED
from mi_interfaces.msg import AircraftState, FdmStatus, LockstepAck, MotionPlan, ObstacleArray

NODE_NAMES = {'fdm': 'mi_fdm', 'sensor': 'mi_sensor_node', 'planner': 'mi_planner',
              'controller': 'mi_controller'}
MODULES = {'fdm': 'mi_fdm.fdm_node', 'sensor': 'mi_sensor.sensor_node',
           'planner': 'mi_planner.planner_node', 'controller': 'mi_controller.controller_node'}
PLANNER_LIBRARY = 'package://mi_planner/data/library.npz'  # the planner's default library
FUZZ_FRAME = 'fuzz'  # child_frame_id of states a test injects, so its own collection skips them


def rss_kib(pid: int) -> int:
    """Resident set size [KiB] of a process (Linux /proc)."""
    with open(f'/proc/{pid}/status') as status:
        for line in status:
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    raise RuntimeError(f'no VmRSS for pid {pid}')


def _fdm_states(items: Iterable) -> Iterator[AircraftState]:
    """The FDM's states among received (state, ...) `items` (None and injected ones left out)."""
    return (m for m, _ in filter(None, items) if m.child_frame_id != FUZZ_FRAME)


@dataclass
class FourNodeFlight:
    """The FDM, sensor, planner and controller of one graph, flying a seeded field."""

    graph: object
    field_seed: int = 3
    max_steps: int = 6000
    altitude: float = 50.0
    lockstep_timeout: float = 0.05
    fdm_params: dict = field(default_factory=dict)
    sensor_params: dict = field(default_factory=dict)
    planner_params: dict = field(default_factory=dict)
    wait_for_subscribers: int = 4   # controller, this test; sensor, planner (+ a recorder)
    keep_states: bool = True        # False: keep only the latest state (long runs)
    processes: dict = field(default_factory=dict)
    restarts: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        g = self.graph
        if self.keep_states:
            self.states = g.collect('/aircraft/state', AircraftState)
        else:
            self.states = [None]
            g.node.create_subscription(AircraftState, '/aircraft/state', self._latest, 1000)
        self.track: list[tuple[float, float, float]] = []  # ENU, every 10th step
        self.plans = g.collect('/plan', MotionPlan, LATCHED)
        self.maps = g.collect('/obstacles', ObstacleArray, LATCHED)
        self.statuses = g.collect('/fdm/status', FdmStatus, QoSProfile(
            depth=1000, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.acks = g.collect('/lockstep/ack', LockstepAck)
        self._health: dict[str, dict] = {}
        for name, node in NODE_NAMES.items():
            g.node.create_subscription(
                String, f'/{node}/health',
                lambda msg, name=name: self._health.__setitem__(name, json.loads(msg.data)),
                LATCHED)

    def _latest(self, msg: AircraftState) -> None:
        self.states[0] = (msg, 0)
        if msg.step % 10 == 0:
            self.track.append((msg.position.x, msg.position.y, msg.position.z))

    def argv(self, name: str) -> list[str]:
        params = {
            'fdm': {'pacing': 'lockstep', 'initial_altitude': self.altitude,
                    'max_steps': self.max_steps, 'lockstep_timeout': self.lockstep_timeout,
                    'lockstep_acks': '[mi_sensor_node,mi_planner]',
                    'wait_for_subscribers': self.wait_for_subscribers, **self.fdm_params},
            'sensor': {'field_seed': self.field_seed, 'lockstep_ack': 'true',
                       **self.sensor_params},
            # the decision chain as mi run wires it (issue 16): sensor -> planner -> controller
            'planner': {'lockstep_ack': 'true', 'sensor_node': 'mi_sensor_node',
                        **self.planner_params},
            'controller': {'library_file': PLANNER_LIBRARY,  # as graph.yaml wires it
                           'planner_node': 'mi_planner'},
        }[name]
        args = [a for key, value in params.items() for a in ('-p', f'{key}:={value}')]
        return self.graph.module(MODULES[name], *(['--ros-args', *args] if args else []))

    def start(self) -> None:
        """Start the three answering nodes, wait until they listen, then the FDM."""
        g = self.graph
        for name in ('sensor', 'planner', 'controller'):
            self.processes[name] = g.start(self.argv(name), name)
        g.wait_for_publishers('/plan', timeout=60)  # the planner loads its libraries
        g.wait_for_publishers('/controls')
        g.wait_for_subscribers('/aircraft/state', count=2, timeout=30)  # the FDM waits for all
        g.wait_for_subscribers('/aircraft/decision_state', count=2, timeout=30)
        g.wait_for_subscribers('/lockstep/ack', count=3, timeout=30)  # planner, controller, us
        self.processes['fdm'] = g.start(self.argv('fdm'), 'fdm')

    def flown(self) -> list[AircraftState]:
        """The FDM's states received so far."""
        return list(_fdm_states(self.states))

    def last(self) -> AircraftState | None:
        """The last FDM state received. Spin predicates call it after every callback, so it
        looks from the end: a copy of every state there (`flown`) made this process fall so far
        behind the 10x lockstep graph that its queue of 1,000 states overflowed."""
        return next(_fdm_states(reversed(self.states)), None)

    def step(self) -> int:
        last = self.last()
        return -1 if last is None else last.step

    def spin_until_step(self, step: int, timeout: float = 120.0) -> None:
        self.graph.spin_until(lambda: self.step() >= step or self.fdm_stopped(), timeout,
                              f'state step {step}')

    def fdm_stopped(self) -> bool:
        return self.processes['fdm'].returncode is not None or any(
            m.status in (FdmStatus.DIVERGED, FdmStatus.GROUND_CONTACT) or 'max_steps' in m.message
            for m, _ in self.statuses)

    def crossed(self, length: float) -> bool:
        last = self.last()
        return last is not None and last.position.y >= length

    def restart(self, name: str, before_start=None) -> object:
        """SIGKILL the node, wait for it to die, run `before_start()`, start it again."""
        process = self.processes[name]
        process.send_signal(signal.SIGKILL)
        process.wait(10)
        if before_start is not None:
            before_start()
        count = self.restarts[name] = self.restarts.get(name, 0) + 1
        self.processes[name] = self.graph.start(self.argv(name), f'{name}-restart{count}')
        return self.processes[name]

    def health(self, name: str) -> dict:
        """The latest ~/health counters of a node ({} before the first)."""
        return self._health.get(name, {})

    def rss_kib(self) -> dict[str, int]:
        """RSS [KiB] of each running node process."""
        return {name: rss_kib(p.pid) for name, p in self.processes.items()
                if p.returncode is None}


SOAK_TOPICS = ('/aircraft/state', '/controls', '/plan', '/obstacles', '/interruptions',
               '/lockstep/ack')
# bag topic -> (node, its ~/health published name): the publisher's own count
PUBLISHED_AS = {'/controls': ('controller', 'controls'), '/plan': ('planner', 'plan'),
                '/obstacles': ('sensor', 'obstacles'),
                '/interruptions': ('planner', 'interruptions')}


@dataclass
class SoakResult:
    """What a soak flight measured: sim and wall seconds, RSS samples, bag against publishers."""

    sim_time: float                      # [s]
    wall_time: float                     # [s]
    final_step: int
    rss: dict[str, list[tuple[float, int]]]  # node -> [(sim time [s], RSS [KiB])]
    bag_counts: dict[str, int]
    published: dict[str, int]            # bag topic -> the publisher's own count
    state_steps_missing: int             # steps 1..final_step without a state in the bag
    state_steps_repeated: int            # steps 1..final_step recorded more than once
    collided: bool
    x_north: float                       # [m] reached

    def rss_growth(self, after: float) -> dict[str, int]:
        """RSS [KiB] at the end minus the first sample at sim time >= after [s], per node."""
        return {name: samples[-1][1] - next(v for t, v in samples if t >= after)
                for name, samples in self.rss.items()}


def soak_field_params(sim_time: float) -> tuple[dict, dict, float]:
    """Sensor and planner parameters of a field long enough for sim_time [s] at 22 m/s, with the
    paper's obstacle density (3 circles and 4 walls per 750 m); returns also its length [m]."""
    length = 750.0 * max(1, math.ceil(22.0 * sim_time / 750.0 + 0.5))
    fields = length / 750.0
    sensor = {'length': length, 'circle_count': round(3 * fields),
              'segment_count': round(4 * fields)}
    return sensor, {'field_length': length}, length


def run_soak(graph, sim_time: float, bag: Path, field_seed: int = 5,
             sample_period: float = 5.0, progress=None) -> SoakResult:
    """Fly sim_time [s] in lockstep over a long field with `mi bag record` running; sample RSS
    every sample_period wall seconds; compare the bag with the publishers' counts at the end."""
    from rclpy.serialization import deserialize_message

    from mi_bringup.bag_io import read_messages
    from mi_common.frames import enu_to_ned
    from mi_sensor.field import FieldSettings, field_from_seed

    sensor, planner, length = soak_field_params(sim_time)
    steps = round(sim_time * 100)
    recorder = graph.start(graph.mi('bag', 'record', str(bag), '--topics', *SOAK_TOPICS),
                           'recorder')
    flight = FourNodeFlight(graph, field_seed=field_seed, max_steps=steps,
                            lockstep_timeout=0.5, sensor_params=sensor,
                            planner_params=planner, wait_for_subscribers=5, keep_states=False)
    flight.start()
    started = time.monotonic()
    rss: dict[str, list] = {}
    next_sample = 0.0

    def sample() -> None:
        now = max(flight.step(), 0) * 0.01
        for name, kib in flight.rss_kib().items():
            rss.setdefault(name, []).append((now, kib))
        if progress is not None:
            progress(now, {n: v[-1][1] for n, v in rss.items()})

    def done() -> bool:
        nonlocal next_sample
        if time.monotonic() - started >= next_sample:
            next_sample += sample_period
            sample()
        return flight.fdm_stopped()

    graph.spin_until(done, 20 * sim_time + 120, f'{sim_time:g} s of sim time')
    wall = time.monotonic() - started
    sample()
    graph.spin_for(2 * 1.0 + 0.5)  # two ~/health periods: the final counts
    published = {topic: flight.health(node).get('published', {}).get(name, 0)
                 for topic, (node, name) in PUBLISHED_AS.items()}
    published['/lockstep/ack'] = sum(flight.health(node).get('published', {})
                                     .get('lockstep/ack', 0) for node in ('sensor', 'planner'))
    assert recorder.stop(timeout=30) == 0, recorder.describe()
    counts: dict[str, int] = {}
    seen: dict[int, int] = {}
    for topic, _, _, data in read_messages(bag):
        counts[topic] = counts.get(topic, 0) + 1
        if topic == '/aircraft/state':
            step = deserialize_message(data, AircraftState).step
            seen[step] = seen.get(step, 0) + 1
    final = max(seen)
    field_ = field_from_seed(field_seed, FieldSettings(**sensor))
    track = enu_to_ned(np.array(flight.track))
    return SoakResult(
        sim_time=final * 0.01, wall_time=wall, final_step=final, rss=rss, bag_counts=counts,
        published=published,
        state_steps_missing=sum(1 for k in range(1, final + 1) if k not in seen),
        state_steps_repeated=sum(1 for k in range(1, final + 1) if seen.get(k, 0) > 1),
        collided=field_.obstacle_set().first_collision(track, 0.0) is not None,
        x_north=float(track[-1, 0]) if len(track) else 0.0)
