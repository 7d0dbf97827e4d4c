"""mi run's monitor (mi_bringup.run_monitor_node): a collision between consecutive states ends
the flight; a straight line across states the monitor missed is not the flown path and does not.

The node is fed states by hand (no graph: its callback is called directly), in a domain leased
for the test so no graph hears it.
"""

import pytest

from mi_bringup.domains import DomainLease
from mi_sensor.field import Field
from mi_sensor.geometry import Circle

FIELD = Field(length=1000.0, width=400.0, start_altitude=50.0,
              obstacles=(Circle(id=0, cx=100.0, cy=0.0, radius=10.0),))


@pytest.fixture
def monitor():
    import rclpy

    from mi_bringup.run_monitor_node import RunMonitor

    lease = DomainLease()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=lease.domain_id)
    node = RunMonitor(FIELD, max_time=90.0, context=context)
    try:
        yield node
    finally:
        node.destroy_node()
        context.try_shutdown()
        lease.release()


def _state(step: int, north: float, east: float = 0.0):
    """An AircraftState at `north`, `east` [m] (core frame), 50 m up, stamped 0.01 s a step."""
    from mi_interfaces.msg import AircraftState

    msg = AircraftState()
    msg.step = step
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(step * 10_000_000, 10**9)
    msg.position.x, msg.position.y, msg.position.z = east, north, 50.0  # ENU
    return msg


def test_a_piece_between_consecutive_states_through_an_obstacle_is_a_collision(monitor):
    monitor._state_callback(_state(7, 85.0))
    assert monitor.end is None
    monitor._state_callback(_state(8, 115.0))  # both outside the circle, the piece through it
    assert monitor.end == 'collision'


def test_no_collision_across_states_the_monitor_missed(monitor):
    monitor._state_callback(_state(7, 85.0))
    monitor._state_callback(_state(50, 115.0))  # 42 states lost: the straight line is no path
    assert monitor.end is None
    monitor._state_callback(_state(51, 300.0, east=40.0))
    assert monitor.end is None
    monitor._state_callback(_state(90, 100.0, east=5.0))  # inside the circle itself
    assert monitor.end == 'collision'


def test_the_goal_line_ends_the_flight(monitor):
    monitor._state_callback(_state(0, 990.0, east=50.0))
    monitor._state_callback(_state(1, 1000.5, east=50.0))
    assert monitor.end == 'crossed'
