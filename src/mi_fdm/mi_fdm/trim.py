"""Trim (steady flight) of the Drift: given airspeed, flight-path angle and turn rate.

A trim is a steady, coordinated (beta = 0) flight: constant body velocity and rates, Euler rates
(0, 0, turn_rate), climb angle gamma. Unknowns [alpha, phi, theta, de, da, dr, dT]; equations:
the six body accelerations vanish and the NED down rate equals -V sin(gamma). The solve is
unconstrained and the limits are checked afterwards, so the error names the limit that
is broken (Stevens & Lewis, "Aircraft Control and Simulation", 3rd ed., sec. 3.6).
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from mi_common.frames import euler_to_quat
from mi_fdm.atmosphere import density, gravity
from mi_fdm.errors import TrimError
from mi_fdm.model import derivative, lift_drag_coefficients, params_array, stall_angle
from mi_fdm.params import DRIFT, DriftParams
from mi_fdm.simulator import body_to_ned

_TOLERANCE = 1e-9  # [m/s^2, rad/s^2, m/s] largest residual accepted as converged


@dataclass(frozen=True)
class Trim:
    """A trim primitive; angles [rad], rates [rad/s], speeds [m/s]; positive turn = right."""

    airspeed: float
    gamma: float  # flight-path angle, positive climbing
    turn_rate: float  # heading rate, positive clockwise seen from above (right turn)
    state: np.ndarray  # (13,) at the NED origin's north/east, heading 0, the trim altitude
    controls: np.ndarray  # (4,) [elevator aileron rudder throttle]
    alpha: float
    beta: float
    phi: float
    theta: float
    dx: float  # [m/s] invariant motion per second in the trim's heading frame: forward,
    dy: float  # [m/s] right,
    dz: float  # [m/s] down,
    dpsi: float  # [rad/s] and heading rate


def _trim_state(z: np.ndarray, airspeed: float, turn_rate: float, altitude: float) -> np.ndarray:
    alpha, phi, theta = z[0], z[1], z[2]
    x = np.zeros(13)
    x[2] = -altitude
    x[3] = airspeed * math.cos(alpha)
    x[5] = airspeed * math.sin(alpha)
    x[6:10] = euler_to_quat(phi, theta, 0.0)
    # Body rates of Euler rates (0, 0, turn_rate) (Beard & McLain eq. 3.2 inverted).
    x[10] = -turn_rate * math.sin(theta)
    x[11] = turn_rate * math.sin(phi) * math.cos(theta)
    x[12] = turn_rate * math.cos(phi) * math.cos(theta)
    return x


def _residual(z: np.ndarray, airspeed: float, gamma: float, turn_rate: float, altitude: float,
              P: np.ndarray) -> np.ndarray:
    x = _trim_state(z, airspeed, turn_rate, altitude)
    dx = np.empty(13)
    derivative(x, z[3:7], P, dx)
    return np.concatenate((dx[3:6], dx[10:13], [dx[2] + airspeed * math.sin(gamma)]))


def _initial_guess(airspeed: float, gamma: float, turn_rate: float, altitude: float,
                   params: DriftParams, P: np.ndarray) -> np.ndarray:
    weight = params.mass * gravity(altitude)
    phi = math.atan2(airspeed * turn_rate, gravity(altitude))
    qs = 0.5 * density(altitude) * airspeed ** 2 * params.wing_area
    cl = weight * math.cos(gamma) / math.cos(phi) / qs
    alpha = (cl - params.CL0) / params.CL_alpha
    drag = qs * lift_drag_coefficients(alpha, P)[1]
    throttle = (drag + weight * math.sin(gamma)) / (params.thrust_to_weight * weight)
    return np.array([alpha, phi, alpha + gamma, 0.0, 0.0, 0.0, throttle])


def trim(airspeed: float, flight_path_angle: float = 0.0, turn_rate: float = 0.0,
         params: DriftParams = DRIFT, altitude: float = 100.0) -> Trim:
    """Coordinated steady flight at airspeed [m/s], gamma [rad], turn_rate [rad/s], altitude [m].

    Raises TrimError naming the broken limit: stall (alpha past the critical angle or more lift
    than CL_max gives), thrust (throttle outside 0..1), a deflection limit, or no convergence.
    """
    if not airspeed > 0.0:
        raise TrimError(f'airspeed must be positive, got {airspeed} m/s')
    P = params_array(params)
    alpha_crit = stall_angle(params)
    cl_max = lift_drag_coefficients(alpha_crit, P)[0] + params.CL_de * params.elevator_limit
    guess = _initial_guess(airspeed, flight_path_angle, turn_rate, altitude, params, P)
    weight = params.mass * gravity(altitude)
    lift_needed = weight * math.cos(flight_path_angle) / math.cos(guess[1])
    available = 0.5 * density(altitude) * airspeed ** 2 * params.wing_area * cl_max
    label = (f'V {airspeed:.2f} m/s, gamma {math.degrees(flight_path_angle):.2f} deg, '
             f'turn {math.degrees(turn_rate):.2f} deg/s')
    if lift_needed > 1.2 * available:  # no attached-flow solution exists at all
        raise TrimError(f'stall: {label} needs CL {guess[0] * params.CL_alpha + params.CL0:.2f}'
                        f' > CL_max {cl_max:.2f}')
    solution = least_squares(_residual, guess, method='lm', xtol=1e-14, ftol=1e-14, gtol=1e-14,
                             args=(airspeed, flight_path_angle, turn_rate, altitude, P))
    z = solution.x
    alpha, phi, theta, (de, da, dr, throttle) = z[0], z[1], z[2], z[3:7]
    if alpha > alpha_crit or alpha < -alpha_crit:
        raise TrimError(f'stall: {label} needs alpha {math.degrees(alpha):.1f} deg, past the '
                        f'critical {math.degrees(alpha_crit):.1f} deg')
    if np.max(np.abs(solution.fun)) > _TOLERANCE:
        raise TrimError(f'solver not converged for {label}: residual '
                        f'{np.max(np.abs(solution.fun)):.2e}')
    if throttle > params.throttle_max:
        raise TrimError(f'thrust limit: {label} needs throttle {throttle:.3f} > '
                        f'{params.throttle_max:g}')
    if throttle < params.throttle_min:
        raise TrimError(f'thrust limit: {label} needs throttle {throttle:.3f} < '
                        f'{params.throttle_min:g} (steeper than the idle glide)')
    limits = (('elevator', de, params.elevator_limit), ('aileron', da, params.aileron_limit),
              ('rudder', dr, params.rudder_limit))
    for name, value, limit in limits:
        if abs(value) > limit:
            raise TrimError(f'deflection limit: {label} needs {name} '
                            f'{math.degrees(value):.1f} deg beyond +-{math.degrees(limit):.1f}')
    state = _trim_state(z, airspeed, turn_rate, altitude)
    velocity = body_to_ned(state) @ state[3:6]  # heading 0, so NED is the trim's heading frame
    return Trim(airspeed=float(airspeed), gamma=float(flight_path_angle),
                turn_rate=float(turn_rate), state=state, controls=np.array(z[3:7]),
                alpha=float(alpha), beta=0.0, phi=float(phi), theta=float(theta),
                dx=float(velocity[0]), dy=float(velocity[1]), dz=float(velocity[2]),
                dpsi=float(turn_rate))


def max_flight_path_angle(airspeed: float, params: DriftParams = DRIFT,
                          altitude: float = 100.0) -> float:
    """Steepest trimmable straight climb angle [rad] at airspeed [m/s] (bisection, 1e-6 rad)."""
    lo, hi = 0.0, math.pi / 2
    trim(airspeed, lo, params=params, altitude=altitude)  # raises if not even level flight
    while hi - lo > 1e-6:
        mid = 0.5 * (lo + hi)
        try:
            trim(airspeed, mid, params=params, altitude=altitude)
            lo = mid
        except TrimError:
            hi = mid
    return lo


def level_airspeed_limits(params: DriftParams = DRIFT, altitude: float = 100.0,
                          cruise: float = 22.0) -> tuple[float, float]:
    """Slowest and fastest trimmable level airspeeds [m/s] (bisection from cruise, 1e-3 m/s)."""
    trim(cruise, params=params, altitude=altitude)  # raises if cruise itself is not trimmable

    def edge(inside: float, outside: float) -> float:
        while abs(outside - inside) > 1e-3:
            mid = 0.5 * (inside + outside)
            try:
                trim(mid, params=params, altitude=altitude)
                inside = mid
            except TrimError:
                outside = mid
        return inside

    return edge(cruise, 0.5), edge(cruise, 4.0 * cruise)
