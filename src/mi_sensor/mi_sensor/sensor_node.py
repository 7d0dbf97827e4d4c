"""mi_sensor_node: the 100 m range sensor on the graph.

Loads a field (`field_file`, or generated from `field_seed` and the field settings), subscribes
mi_interfaces/AircraftState on /aircraft/state (sensor-data QoS: best effort, keep last 5) and
publishes what has been seen as mi_interfaces/ObstacleArray on /obstacles (reliable,
transient-local, depth 1: once at start, the empty map, then only when something new was seen)
and a visualization_msgs/MarkerArray on /obstacles/markers (same QoS; on news and every
`marker_period` seconds for the moving sensing circle).

With `lockstep_ack` it answers every state on /lockstep/ack (LockstepAck) once it has published
what that state revealed, for the FDM's lockstep pacing.

Parameters: field_file, field_seed, frame_id, marker_period, show_unknown, lockstep_ack, one per
field of SensorSettings (sensing_range, wall_growth_step) and of FieldSettings (length, ...).
They are read at start; a bad value or field file logs one clear error and the node exits with
status 1. A state with a non-finite field (`aircraft/state.<field>`) or a stamp before the last
state used (`aircraft/state.header.stamp`) is dropped, not acknowledged, counted on `~/health`
(mi_common.ros_runtime.InputHealth) and warned about (rate-limited).

A restarted sensor starts from an empty map again and re-publishes what it sees; the planner
keeps the obstacles it already knew (it merges maps by obstacle id).
"""

import dataclasses
import sys

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from visualization_msgs.msg import MarkerArray

from mi_common.conversions import check_state_msg
from mi_common.errors import InvalidMessageError
from mi_common.frames import enu_to_ned
from mi_common.ros_runtime import LATCHED, STREAM_DEPTH, InputHealth, run_node
from mi_interfaces.msg import AircraftState, LockstepAck, ObstacleArray
from mi_sensor.conversions import field_markers, obstacles_to_msg
from mi_sensor.errors import InvalidPositionError
from mi_sensor.field import FieldSettings, field_from_seed, load_field
from mi_sensor.sensor import RangeSensor, SensorSettings

WARN_PERIOD = 5.0  # [s] least interval between two warnings about bad input


class SensorNode(Node):
    """Range sensor emulator: AircraftState in, ObstacleArray and MarkerArray out."""

    def __init__(self) -> None:
        super().__init__('mi_sensor_node')
        inherited = set(self.list_parameters([], 0).names)  # use_sim_time and the like
        field_file = self.declare_parameter('field_file', '').value
        field_seed = self.declare_parameter('field_seed', 0).value
        self.frame_id = self.declare_parameter('frame_id', 'map').value
        self.marker_period = Duration(
            seconds=self.declare_parameter('marker_period', 0.5).value)
        self.show_unknown = self.declare_parameter('show_unknown', True).value
        lockstep_ack = self.declare_parameter('lockstep_ack', False).value
        sensor_settings = self._settings(SensorSettings)
        field_settings = self._settings(FieldSettings)
        if field_file:
            self.field = load_field(field_file)
            source = field_file
        else:
            self.field = field_from_seed(field_seed, field_settings)
            source = f'seed {field_seed}'
        self.sensor = RangeSensor(self.field, sensor_settings)
        self.last_state_ns = -1
        self.health = InputHealth(self, WARN_PERIOD)
        self.own_parameters = set(self.list_parameters([], 0).names) - inherited
        self.add_on_set_parameters_callback(self._parameters_callback)

        self.obstacles_pub = self.create_publisher(ObstacleArray, '/obstacles', LATCHED)
        self.markers_pub = self.create_publisher(MarkerArray, '/obstacles/markers', LATCHED)
        self.ack_pub = (self.create_publisher(LockstepAck, '/lockstep/ack', STREAM_DEPTH)
                        if lockstep_ack else None)
        self.create_subscription(AircraftState, '/aircraft/state', self._state_callback,
                                 qos_profile_sensor_data)
        now = self.get_clock().now()
        self._publish(now.to_msg(), None)
        self.last_markers = now
        self.get_logger().info(
            f'field from {source}: {len(self.field.obstacles)} obstacles, '
            f'{self.field.length:g} m x {self.field.width:g} m; '
            f'sensing range {sensor_settings.sensing_range:g} m')

    def _settings(self, cls: type) -> object:
        """A settings dataclass with one declared parameter per field, same name and type."""
        values = {f.name: self.declare_parameter(f.name, f.default).value
                  for f in dataclasses.fields(cls)}
        return cls(**values)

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
        self.health.count_received('aircraft/state')
        if self._process_state(msg) and self.ack_pub is not None:
            self.ack_pub.publish(LockstepAck(header=msg.header, node=self.get_name(),
                                             step=msg.step))
            self.health.count_published('lockstep/ack')

    def _process_state(self, msg: AircraftState) -> bool:
        """Sense from one state; False if it was dropped."""
        try:
            self.last_state_ns = check_state_msg(msg, self.last_state_ns)
        except InvalidMessageError as error:
            self.health.drop(f'aircraft/state.{error.field}', str(error))
            return False
        p = msg.position
        position = enu_to_ned(np.array([p.x, p.y, p.z]))
        try:
            news = self.sensor.update(position)
        except InvalidPositionError as error:
            self.health.drop('aircraft/state.position', f'state {msg.step}: {error}')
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
