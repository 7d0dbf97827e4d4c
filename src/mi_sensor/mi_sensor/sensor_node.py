"""mi_sensor_node: the 100 m range sensor on the graph.

Loads a field (`field_file`, or generated from `field_seed` and the field settings), subscribes
mi_interfaces/AircraftState on aircraft/decision_state, the FDM's decision states (topic names
are relative: /aircraft/decision_state in the root namespace; mi_common.ros_runtime's
DECISION_STATES QoS: reliable, keep last 1) and
publishes what has been seen as mi_interfaces/ObstacleArray on /obstacles (reliable,
transient-local, depth 1: once at start, the empty map, then only when something new was seen)
and a visualization_msgs/MarkerArray on /obstacles/markers (same QoS; on news and every
`marker_period` seconds for the moving sensing circle).

It senses on the decision states only (mi_common.cadence: every `step_period` of sim time, the
planner's decision period; 0.1 s, every 10th state at 100 Hz), as the in-process harness does;
the FDM publishes those on their own topic, so the states between never reach this node.
With `lockstep_ack` it answers every decision state on /lockstep/ack (LockstepAck, `revision`
the map's after that state) once it has published what the state revealed: the planner decides
on that map, and the FDM's lockstep pacing waits for it.

Parameters: one per field of SensorNodeSettings (field_file, field_seed, frame_id, ...), of
SensorSettings (sensing_range, wall_growth_step) and of FieldSettings (length, ...).
They are read at start; a bad value or field file logs one clear error and the node exits with
status 1. A state with a non-finite field (`aircraft/decision_state.<field>`) or a stamp before
the last state used (`aircraft/decision_state.header.stamp`) is dropped, not acknowledged,
counted on `~/health`
(mi_common.ros_runtime.InputHealth) and warned about (rate-limited).

A restarted sensor starts from an empty map again and re-publishes what it sees; the planner
keeps the obstacles it already knew (it merges maps by obstacle id).
"""

import math
import sys
from dataclasses import dataclass

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from mi_common.cadence import Cadence
from mi_common.conversions import flight_state_from_msg
from mi_common.ros_runtime import (
    DECISION_STATES,
    LATCHED,
    STREAM_DEPTH,
    InputHealth,
    run_node,
    settings_from_parameters,
)
from mi_interfaces.msg import AircraftState, LockstepAck, ObstacleArray
from mi_sensor.conversions import field_markers, obstacles_to_msg
from mi_sensor.errors import FieldError, InvalidPositionError
from mi_sensor.field import FieldSettings, field_from_seed, load_field
from mi_sensor.sensor import RangeSensor, SensorSettings


@dataclass(frozen=True)
class SensorNodeSettings:
    """ROS parameters of the node itself (the sensor's are SensorSettings', the generated
    field's FieldSettings')."""

    field_file: str = ''          # obstacle field YAML (mi sensor field ...); '' = generate
    field_seed: int = 0           # seed of the generated field when field_file is ''
    frame_id: str = 'map'         # frame of obstacles and obstacles/markers (ENU)
    marker_period: float = 0.5    # [s] least interval of marker updates without news
    show_unknown: bool = True     # also draw the obstacles not seen yet (faded)
    step_period: float = 0.1      # [s] sim time between sensings (the decision period)
    lockstep_ack: bool = False    # answer each decision state on lockstep/ack (lockstep pacing)
    warn_period: float = 5.0      # [s] wall, least spacing of repeated warnings

    def __post_init__(self) -> None:
        if self.field_seed < 0:
            raise FieldError(f'field_seed must be >= 0, got {self.field_seed}')
        if not (math.isfinite(self.marker_period) and self.marker_period >= 0):
            raise FieldError(f'marker_period must be >= 0 s, got {self.marker_period}')
        if not (math.isfinite(self.step_period) and self.step_period > 0):
            raise FieldError(f'step_period must be > 0 s, got {self.step_period}')


class SensorNode(Node):
    """Range sensor emulator: decision states (AircraftState) in, ObstacleArray and MarkerArray
    out."""

    def __init__(self) -> None:
        super().__init__('mi_sensor_node')
        inherited = set(self.list_parameters([], 0).names)  # use_sim_time and the like
        self.settings = s = settings_from_parameters(self, SensorNodeSettings())
        sensor_settings = settings_from_parameters(self, SensorSettings())
        field_settings = settings_from_parameters(self, FieldSettings())
        if s.field_file:
            self.field = load_field(s.field_file)
            source = s.field_file
        else:
            self.field = field_from_seed(s.field_seed, field_settings)
            source = f'seed {s.field_seed}'
        self.frame_id = s.frame_id
        self.marker_period = Duration(seconds=s.marker_period)
        self.show_unknown = s.show_unknown
        self.sensor = RangeSensor(self.field, sensor_settings)
        self.cadence = Cadence(s.step_period)
        self.last_state_ns = -1
        self.health = InputHealth(self, s.warn_period)
        self.own_parameters = set(self.list_parameters([], 0).names) - inherited
        self.add_on_set_parameters_callback(self._parameters_callback)

        self.obstacles_pub = self.create_publisher(ObstacleArray, 'obstacles', LATCHED)
        self.markers_pub = self.create_publisher(MarkerArray, 'obstacles/markers', LATCHED)
        self.ack_pub = (self.create_publisher(LockstepAck, 'lockstep/ack', STREAM_DEPTH)
                        if s.lockstep_ack else None)
        self.create_subscription(AircraftState, 'aircraft/decision_state', self._state_callback,
                                 DECISION_STATES)
        now = self.get_clock().now()
        self._publish(now.to_msg(), None)
        self.last_markers = now
        self.get_logger().info(
            f'field from {source}: {len(self.field.obstacles)} obstacles, '
            f'{self.field.length:g} m x {self.field.width:g} m; '
            f'sensing range {sensor_settings.sensing_range:g} m')

    def _parameters_callback(self, parameters: list) -> SetParametersResult:
        """Refuse run-time changes of this node's own parameters: they are read at start."""
        own = [p.name for p in parameters if p.name in self.own_parameters]
        if own:
            return SetParametersResult(
                successful=False, reason=f'{", ".join(own)}: read at start only; restart')
        return SetParametersResult(successful=True)

    def _publish(self, stamp, position: np.ndarray | None) -> None:
        known = self.sensor.known.obstacles
        self.obstacles_pub.publish(obstacles_to_msg(
            known, stamp, self.frame_id, self.sensor.settings.sensing_range,
            self.sensor.revision))
        self.health.count_published('obstacles')
        self._publish_markers(stamp, position)

    def _publish_markers(self, stamp, position: np.ndarray | None) -> None:
        self.markers_pub.publish(field_markers(
            self.field, self.sensor.known.obstacles, stamp, self.frame_id, position,
            self.sensor.settings.sensing_range, self.show_unknown))
        self.health.count_published('obstacles/markers')
        self.last_markers = self.get_clock().now()

    def _state_callback(self, msg: AircraftState) -> None:
        stamp_ns = self.health.checked_state(msg, self.last_state_ns, 'aircraft/decision_state')
        if stamp_ns is None:
            return
        self.last_state_ns = stamp_ns
        if not self._process_state(msg):
            return
        if self.ack_pub is not None and self.cadence.on_grid(stamp_ns):
            self.ack_pub.publish(LockstepAck(header=msg.header, node=self.get_name(),
                                             step=msg.step, revision=self.sensor.revision))
            self.health.count_published('lockstep/ack')

    def _process_state(self, msg: AircraftState) -> bool:
        """Sense from one checked state (a repeat senses nothing new); False if it was
        dropped."""
        position = flight_state_from_msg(msg).position
        try:
            news = self.sensor.update(position)
        except InvalidPositionError as error:
            self.health.drop('aircraft/decision_state.position', f'state {msg.step}: {error}')
            return False
        if news:
            self._publish(msg.header.stamp, position)
        elif self.get_clock().now() - self.last_markers >= self.marker_period:
            self._publish_markers(msg.header.stamp, position)
        return True


def main(args: list[str] | None = None) -> int:
    return run_node(SensorNode, args)


if __name__ == '__main__':
    sys.exit(main())
