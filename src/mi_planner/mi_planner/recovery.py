"""Where a restarted planner starts: the library trim nearest to the aircraft's current motion.

A planner started mid-flight (after a crash, or late) cannot assume the start trim: the aircraft
may be turning, climbing or mid-maneuver. It plans from the trim whose invariant motion is
nearest to the measured one, at the current pose; the controller then converges onto that
trim's reference. Distance: the differences in airspeed [m/s], flight-path angle [rad] and turn
rate [rad/s], each divided by its scale in `TrimMatchScales`, summed in squares.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

from mi_planner.errors import PlanningError
from mi_planner.library import Trim


@dataclass(frozen=True)
class TrimMatchScales:
    """Differences that count as one unit of distance (the library's trim spacing)."""

    airspeed: float = 3.0           # [m/s] the level trims are 3 m/s apart
    flight_path_angle: float = 0.1  # [rad]
    turn_rate: float = 0.2          # [rad/s] the 30 and 45 deg turns are 0.19 rad/s apart


def turn_rate_of(roll: float, pitch: float, pitch_rate: float, yaw_rate: float) -> float:
    """Heading rate [rad/s] (clockwise from north) from 3-2-1 Euler kinematics:
    psi_dot = (q sin(phi) + r cos(phi)) / cos(theta), body rates q, r FRD [rad/s]."""
    return (pitch_rate * math.sin(roll) + yaw_rate * math.cos(roll)) / math.cos(pitch)


def nearest_trim(trims: Sequence[Trim], airspeed: float, flight_path_angle: float,
                 turn_rate: float, scales: TrimMatchScales = TrimMatchScales()) -> int:
    """Id of the trim nearest to airspeed [m/s], flight-path angle [rad], turn rate [rad/s]."""
    values = (airspeed, flight_path_angle, turn_rate)
    if not trims:
        raise PlanningError('the library has no trims')
    if not all(math.isfinite(v) for v in values):
        raise PlanningError(f'cannot match a trim to non-finite motion {values}')

    def distance(trim: Trim) -> float:
        return (((trim.airspeed - airspeed) / scales.airspeed) ** 2
                + ((trim.flight_path_angle - flight_path_angle) / scales.flight_path_angle) ** 2
                + ((trim.turn_rate - turn_rate) / scales.turn_rate) ** 2)

    return min(trims, key=distance).id
