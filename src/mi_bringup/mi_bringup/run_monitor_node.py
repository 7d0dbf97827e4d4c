"""The watcher of `mi run`: follows /aircraft/state and /fdm/status and says when the flight is
over (goal line crossed, a true obstacle of the field hit, the ground reached, the sim-time
limit, or the FDM stopped), and when the graph has gone quiet after the FDM was stopped.

It runs inside the `mi run` process on the caller's context and executor; the numbers of the
report come from the bag afterwards (mi_bringup.flight_report), not from here.

A collision is judged on the piece between two consecutive states only. On a loaded machine the
monitor can fall behind the lockstep graph (about a thousand states a second) and lose states
from its queue; a straight line across such a gap is not the flown path, and it ended flights
early as "collisions" that the bag's path did not have (bench/chaos.py, 2026-12-22: steps 2610
and 4138 of two flights, their previous state at least 867 steps before). Across a gap only
the state's own position is checked; the report still finds a collision the monitor missed.
"""

from __future__ import annotations

import time

import numpy as np
from rclpy.node import Node

from mi_common.frames import enu_to_ned
from mi_common.ros_runtime import LATCHED
from mi_interfaces.msg import AircraftState, FdmStatus, LockstepAck, MotionPlan, TrackingError
from mi_sensor.field import Field


class RunMonitor(Node):
    """Sets `end` (a reason string) once the flight is over; `quiet_for()` [s wall] since the
    last message of any watched topic."""

    def __init__(self, field: Field, max_time: float, **kwargs) -> None:
        super().__init__('mi_run_monitor', **kwargs)
        self.field = field
        self.obstacles = field.obstacle_set()
        self.max_time = max_time
        self.end: str | None = None
        self.last_step = -1
        self.sim_time = 0.0
        self._previous: tuple[int, np.ndarray] | None = None  # (step, NED position [m])
        self._last_message = time.monotonic()
        self.create_subscription(AircraftState, '/aircraft/state', self._state_callback, 100)
        self.create_subscription(FdmStatus, '/fdm/status', self._status_callback, LATCHED)
        for msg_type, topic, qos in ((TrackingError, '/tracking_error', 100),
                                     (LockstepAck, '/lockstep/ack', 100),
                                     (MotionPlan, '/plan', LATCHED)):
            self.create_subscription(msg_type, topic, self._touch, qos)

    def quiet_for(self) -> float:
        return time.monotonic() - self._last_message

    def _touch(self, _msg: object) -> None:
        self._last_message = time.monotonic()

    def _finish(self, reason: str) -> None:
        if self.end is None:
            self.end = reason
            self.get_logger().info(f'flight over at step {self.last_step}: {reason}')

    def _state_callback(self, msg: AircraftState) -> None:
        self._touch(msg)
        position = enu_to_ned(np.array([msg.position.x, msg.position.y, msg.position.z]))
        self.last_step = max(self.last_step, msg.step)
        self.sim_time = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        previous, self._previous = self._previous, (msg.step, position)
        # the piece from the previous state only when it is the step before (see the docstring)
        piece = (np.vstack([previous[1], position])
                 if previous is not None and msg.step == previous[0] + 1 else position)
        if position[0] >= self.field.length:
            self._finish('crossed')
        elif self.obstacles.first_collision(piece, 0.0) is not None:
            self._finish('collision')
        elif -position[2] <= 0.0:
            self._finish('ground')
        elif self.sim_time >= self.max_time - 1e-9:
            self._finish('max time')

    def _status_callback(self, msg: FdmStatus) -> None:
        if msg.status in (FdmStatus.GROUND_CONTACT, FdmStatus.DIVERGED):
            self._finish(f'fdm stopped: {msg.message}')
        elif msg.message.startswith('reached max_steps'):
            self._finish('max time')
