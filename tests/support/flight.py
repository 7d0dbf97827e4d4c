"""The four-node graph flying a field in lockstep, with restarts, health counters and RSS.

Used by tests/test_reliability.py and bench/soak.py::

    flight = FourNodeFlight(graph, field_seed=3, max_steps=6000)
    flight.start()                       # sensor, planner, controller, then the FDM
    flight.spin_until_step(1200)
    flight.restart('planner')            # SIGKILL, then the same node started again
    flight.spin_until_done(240)          # crossed the goal line or max_steps reached
    health = flight.health('planner')    # the node's ~/health counters (dict)

Lockstep waits for the controller and the sensor's and planner's acks; `lockstep_timeout` is
short (50 ms) so that a killed node costs little wall time while it restarts.
"""

from __future__ import annotations

import json
import signal
from dataclasses import dataclass, field

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from mi_interfaces.msg import AircraftState, FdmStatus, LockstepAck, MotionPlan, ObstacleArray

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
NODE_NAMES = {'fdm': 'mi_fdm', 'sensor': 'mi_sensor_node', 'planner': 'mi_planner',
              'controller': 'mi_controller'}
MODULES = {'fdm': 'mi_fdm.fdm_node', 'sensor': 'mi_sensor.sensor_node',
           'planner': 'mi_planner.planner_node', 'controller': 'mi_controller.controller_node'}
FUZZ_FRAME = 'fuzz'  # child_frame_id of states a test injects, so its own collection skips them


def rss_kib(pid: int) -> int:
    """Resident set size [KiB] of a process (Linux /proc)."""
    with open(f'/proc/{pid}/status') as status:
        for line in status:
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    raise RuntimeError(f'no VmRSS for pid {pid}')


@dataclass
class FourNodeFlight:
    """The FDM, sensor, planner and controller of one graph, flying a seeded field."""

    graph: object
    field_seed: int = 3
    max_steps: int = 6000
    altitude: float = 50.0
    lockstep_timeout: float = 0.05
    sensor_params: dict = field(default_factory=dict)
    planner_params: dict = field(default_factory=dict)
    wait_for_subscribers: int = 4   # sensor, planner, controller and this test
    processes: dict = field(default_factory=dict)
    restarts: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        g = self.graph
        self.states = g.collect('/aircraft/state', AircraftState)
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

    def argv(self, name: str) -> list[str]:
        params = {
            'fdm': {'pacing': 'lockstep', 'initial_altitude': self.altitude,
                    'max_steps': self.max_steps, 'lockstep_timeout': self.lockstep_timeout,
                    'lockstep_acks': '[mi_sensor_node,mi_planner]',
                    'wait_for_subscribers': self.wait_for_subscribers},
            'sensor': {'field_seed': self.field_seed, 'lockstep_ack': 'true',
                       **self.sensor_params},
            'planner': {'lockstep_ack': 'true', **self.planner_params},
            'controller': {},
        }[name]
        args = [a for key, value in params.items() for a in ('-p', f'{key}:={value}')]
        return self.graph.module(MODULES[name], *(['--ros-args', *args] if args else []))

    def start(self) -> None:
        """Start the three answering nodes, wait until they listen, then the FDM."""
        g = self.graph
        for name in ('sensor', 'planner', 'controller'):
            self.processes[name] = g.start(self.argv(name), name)
        g.wait_for_publishers('/plan')
        g.wait_for_subscribers('/aircraft/state', count=self.wait_for_subscribers, timeout=30)
        self.processes['fdm'] = g.start(self.argv('fdm'), 'fdm')

    def flown(self) -> list[AircraftState]:
        """The FDM's states received so far (injected ones left out)."""
        return [m for m, _ in self.states if m.child_frame_id != FUZZ_FRAME]

    def step(self) -> int:
        flown = self.flown()
        return flown[-1].step if flown else -1

    def spin_until_step(self, step: int, timeout: float = 120.0) -> None:
        self.graph.spin_until(lambda: self.step() >= step or self.fdm_stopped(), timeout,
                              f'state step {step}')

    def fdm_stopped(self) -> bool:
        return self.processes['fdm'].returncode is not None or any(
            m.status in (FdmStatus.DIVERGED, FdmStatus.GROUND_CONTACT) or 'max_steps' in m.message
            for m, _ in self.statuses)

    def crossed(self, length: float) -> bool:
        flown = self.flown()
        return bool(flown) and flown[-1].position.y >= length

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
