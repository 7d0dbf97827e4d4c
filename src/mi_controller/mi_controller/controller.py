"""Closed-loop tracking of motion primitives: eq. 2 state feedback blended with L1 (Fig. 4).

Frames and units: world NED [m], body FRD, 3-2-1 Euler angles [rad], SI units throughout. The
controller runs once per flight-model step (`ControllerSettings.sample_period`).

Outer loop (paper Sec. III.B). Eq. 2 maps attitude and speed errors to body-rate and speed-rate
commands,

    [p_c q_c r_c a_c] = K_p M(phi, theta) [phi_d - phi, theta_d - theta, psi_d - psi, u_d - u]
                        + [p_ff q_ff r_ff 0],

with K_p = diag(gain_roll, gain_pitch, gain_heading, gain_speed) [1/s], M the Euler-rate to
body-rate matrix of eq. 2 (`euler_rate_matrix`), the heading error wrapped to (-pi, pi] and the
fourth row read as a commanded rate of change of airspeed a_c [m/s^2] (the same "gain times angle
error gives a rate" reading as the first three rows). The targets come from the blend below.

Position guidance (Park, Deyst & How 2004). The aircraft is matched to the closest point of the
reference path within `path_window` of the plan time. With L1 = damping * period * V / pi
(clamped to [l1_min, l1_max], so the look-ahead point stays inside the 100 m sensing radius) and
K = 4 damping^2, a correction acceleration a = -K V^2 / L1 sin(eta), eta = asin(e / L1) + angle
error (clamped to +-90 deg), and an aim angle -asin(e / L1) (the direction of the look-ahead point
on the path's tangent) are computed in two planes:
- lateral: e the cross-track offset (positive right of the path), the angle error course minus
  path course, V the groundspeed; a becomes a roll correction atan(a / g) about the reference roll
  (no 1/cos(theta) as in ArduPilot: the reference already carries the pitch of climbs and loops,
  and 1/cos(theta) diverges in them) and a heading-rate feed-forward; the aim angle (clamped to
  max_heading_aim) shifts the heading target. Both fade with cos(path flight-path angle), since
  course and cross-track lose meaning where the path is vertical;
- vertical: e the height above the path point, the angle error flight-path angle minus path
  flight-path angle, V the inertial speed; a becomes a pitch-rate feed-forward a / V and the aim
  angle (clamped to max_climb_aim) shifts the pitch target.
The path's curvature enters through the reference roll, pitch and body rates of the primitive
(feed-forward), so L1 only corrects. An along-track error (reference ahead of the aircraft at
plan time) raises the speed target by along_track_gain * error, at most max_speed_correction.

Energy to pitch. The speed target is held by throttle alone until the throttle saturates: the
Drift glides on so little drag (CD0 0.008) that at idle it cannot shed speed, and at full
throttle it cannot gain it in a climb. The throttle command the inner loop could not give at
its last step, `throttle_excess` = unclamped - clamped [throttle units] (negative below
throttle_min: too fast), is the speed-rate a_x = throttle_excess / throttle_kp [m/s^2] the
speed loop still asks for; a climb angle of -energy_pitch_fraction * a_x / g (total energy: a
climb at gamma trades g sin(gamma) of speed rate) is added to the pitch target, clamped to
+-max_climb_aim and faded with cos(path flight-path angle) like the lateral terms. The
aircraft then holds its along-track position by flying above the path when it is too fast (or
below it when too slow): an error in height that stays bounded instead of one along the path
that grows. energy_pitch_fraction 0 turns it off.

Blend (Fig. 4). The weight of L1 guidance is lambda(e) = smoothstep((e - blend_low) /
(blend_high - blend_low)) = s^2 (3 - 2 s), s clamped to [0, 1], of the distance e [m] from the
aircraft to the matched path point (defaults 1 m, about a wingspan, and 10 m, a fifth of L1):
monotone, C1, exactly 0 below blend_low and exactly 1 above blend_high. The along-track part of
the position error is left out of e because lateral and vertical guidance cannot remove it (the
speed target does). The targets fed to eq. 2:

    phi_d = phi_ref + lambda * roll correction
    theta_d = theta_ref + lambda * climb aim + energy pitch
    psi_d = psi_ref + lambda * heading aim
    [p q r]_ff = [p q r]_ref + lambda * M3(phi, theta) [0, pitch rate, heading rate]

so lambda = 0 is pure eq. 2 state feedback on the reference, and lambda = 1 is L1 guidance, its
attitude targets fed through the same eq. 2. The residual position error at rest lies between
blend_low and where lambda becomes effective (about 1.5 m with the defaults).

Inner loop. PI on the rate errors, plus the reference controls as feed-forward:
    elevator = ff - (kp_q e_q + I_q)          (positive elevator pitches nose down)
    aileron  = ff + (kp_p e_p + I_p)          (positive aileron rolls right wing down)
    rudder   = ff - (kp_r e_r + I_r),  e_r = r_c - r + sideslip_gain * beta
                                               (positive rudder yaws nose left; beta > 0 asks
                                                for nose right, which turns into the wind)
    throttle = ff + (kp_t a_c + I_t)
Anti-windup by integrator clamping: an integration step may bring the output up to its limit
(surfaces +-surface_limit, throttle 0..1) but not past it, so a saturated channel's integrator
stops growing and the output leaves the limit as soon as the error reverses; each integrator is
also clamped to the channel's range.
"""

import math
from dataclasses import dataclass

import numpy as np

from mi_common.flight_state import FlightState
from mi_common.frames import wrap_angle
from mi_controller.errors import ControllerError
from mi_controller.reference import ANGLE_COLUMNS, Reference

GRAVITY = 9.80665  # [m/s^2] standard gravity


@dataclass(frozen=True)
class ControllerSettings:
    """Gains and limits of the primitive tracker (defaults tuned on the Drift model, 100 Hz).

    Why these numbers (Drift at 22 m/s, dimensional derivatives from mi_fdm.params): the rate
    loops close at about 115 1/s (roll: L_p -59 1/s plus L_da 1130 1/s^2 * 0.05), 40 1/s (pitch:
    M_q -17 plus M_de 250 * 0.1) and 25 1/s (yaw: N_r -6.5 plus N_dr 89 * 0.2), all stable at
    the 100 Hz step; the eq. 2 attitude gains (6, 4, 3 1/s) sit 4-20x below them, and were
    picked with the speed gain (1 1/s) and the sideslip gain by minimising the settling times of
    `mi controller settling` without overshoot out of the 10 % band. L1: period 10 s and damping
    0.75 (ArduPilot's value for very agile aircraft) give L1 = 52.5 m at 22 m/s, inside the
    100 m sensing radius up to 41 m/s (l1_max clamps beyond), comparable to the 49 m radius of a
    45 deg bank turn and short enough for primitives a few seconds long; PX4's 20 s would put
    L1 at 105 m, outside the sensing radius.
    """

    sample_period: float = 0.01     # [s] time between `command` calls (the FDM step)
    # Eq. 2 diagonal gain K_p [1/s].
    gain_roll: float = 6.0
    gain_pitch: float = 4.0
    gain_heading: float = 3.0
    gain_speed: float = 1.0
    # L1 guidance.
    l1_period: float = 10.0         # [s]
    l1_damping: float = 0.75        # [-]
    l1_min: float = 10.0            # [m] floor for low groundspeeds
    l1_max: float = 95.0            # [m] inside the 100 m sensing radius
    max_roll_correction: float = 0.7854  # [rad] 45 deg
    max_pitch_rate_correction: float = 0.5  # [rad/s]
    max_heading_aim: float = 0.7854  # [rad] 45 deg, as ArduPilot's eta1 clamp
    max_climb_aim: float = 0.3491    # [rad] 20 deg
    # Blend and path matching.
    position_feedback: bool = True  # False: pure eq. 2 on the reference states (lambda = 0)
    blend_low: float = 1.0          # [m] about a wingspan
    blend_high: float = 10.0        # [m] a fifth of L1
    path_window: float = 5.0        # [s] closest-point search around the plan time
    along_track_gain: float = 0.2   # [1/s]
    max_speed_correction: float = 3.0  # [m/s]
    energy_pitch_fraction: float = 0.0  # [-] of the speed rate throttle cannot give, as a climb
    # Inner loop.
    pitch_rate_kp: float = 0.1      # [rad elevator per rad/s]
    pitch_rate_ki: float = 0.3      # [rad elevator per rad]
    roll_rate_kp: float = 0.05      # [rad aileron per rad/s]
    roll_rate_ki: float = 0.2       # [rad aileron per rad]
    yaw_rate_kp: float = 0.2        # [rad rudder per rad/s]
    yaw_rate_ki: float = 0.2        # [rad rudder per rad]
    sideslip_gain: float = 5.0      # [1/s] yaw rate asked per rad of sideslip
    throttle_kp: float = 0.34       # [1 per m/s^2]: 1 / (thrust-to-weight 0.3 * g)
    throttle_ki: float = 0.1        # [1 per m/s]
    surface_limit: float = 0.4363   # [rad] ControlSurfaces.msg limits
    throttle_min: float = 0.0
    throttle_max: float = 1.0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if isinstance(value, float) and not np.isfinite(value):
                raise ControllerError(f'controller setting {name} is not finite: {value}')
        positive = ('sample_period', 'l1_period', 'l1_damping', 'l1_min', 'surface_limit',
                    'path_window')
        for name in positive:
            if getattr(self, name) <= 0:
                raise ControllerError(f'controller setting {name} must be > 0, got '
                                      f'{getattr(self, name)}')
        for name, value in vars(self).items():
            nonnegative = ('_kp', '_ki', '_correction', '_aim', '_fraction')
            if ('gain' in name or name.endswith(nonnegative)) and value < 0:
                raise ControllerError(f'controller setting {name} must be >= 0, got {value}')
        if self.l1_max < self.l1_min:
            raise ControllerError(f'l1_max {self.l1_max} m is below l1_min {self.l1_min} m')
        if not 0 <= self.blend_low < self.blend_high:
            raise ControllerError('need 0 <= blend_low < blend_high, got '
                                  f'{self.blend_low} m and {self.blend_high} m')
        if not self.throttle_min < self.throttle_max:
            raise ControllerError('throttle_min must be below throttle_max')


DEFAULT_SETTINGS = ControllerSettings()
# The tuning for turbulence and a wrong model, chosen on the robustness matrix's development
# seeds (docs/results/robustness/development/controller.md): the along-track loop ten times
# firmer (half of the error there is along the path, from gusts and drag the model does not
# know), L1 in full from 3 m instead of 10 m, and a quarter of the speed rate a saturated
# throttle cannot give flown as a climb. Not the default: the libraries were built, and the
# still-air experiments flown, with DEFAULT_SETTINGS.
MOVING_AIR_SETTINGS = ControllerSettings(along_track_gain=2.0, max_speed_correction=5.0,
                                         blend_high=3.0, energy_pitch_fraction=0.25)
CONTROLLER_TUNINGS = {'default': DEFAULT_SETTINGS, 'moving-air': MOVING_AIR_SETTINGS}


@dataclass(frozen=True)
class TrackingError:
    """Diagnostics of one command: how far the aircraft is from its reference.

    `position_error` is reference minus aircraft at the plan time (NED [m]); `cross_track_error`
    [m] the horizontal offset from the matched path point, positive right of the path;
    `vertical_error` [m] the height above it; `path_distance` [m] the distance to it, which sets
    the blend weight `blend` (0 = pure state feedback, 1 = L1 guidance); `state_error` the eq. 1
    state of the reference minus the aircraft's, angles wrapped.
    """

    reference_time: float
    path_time: float
    position_error: np.ndarray
    position_error_norm: float
    cross_track_error: float
    vertical_error: float
    path_distance: float
    blend: float
    state_error: np.ndarray


def _clamp(value: float, low: float, high: float) -> float:
    """`value` limited to [low, high] (scalar; np.clip is slow on Python floats)."""
    return min(max(float(value), low), high)


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """The 4x4 matrix M of eq. 2: Euler-angle rates (and speed) to body rates (and speed)."""
    sp, cp = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return np.array([
        [1.0, 0.0, -st, 0.0],
        [0.0, cp, sp * ct, 0.0],
        [0.0, -sp, cp * ct, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ])


def state_feedback(gains: np.ndarray, phi: float, theta: float,
                   error: np.ndarray) -> np.ndarray:
    """Eq. 2: `[p_c q_c r_c a_c] = diag(gains) M(phi, theta) error` (rad/s, m/s^2).

    `error` is `[phi_d - phi, theta_d - theta, psi_d - psi, u_d - u]`; the roll and heading
    errors are wrapped to (-pi, pi] here, so a target across +-pi takes the short way.
    """
    return np.array(_state_feedback(*np.asarray(gains, dtype=float).tolist(), phi, theta,
                                    *np.asarray(error, dtype=float).tolist()))


def _state_feedback(g_p: float, g_q: float, g_r: float, g_a: float, phi: float, theta: float,
                    e_roll: float, e_pitch: float, e_heading: float,
                    e_speed: float) -> tuple[float, float, float, float]:
    """`state_feedback` on Python floats, M's rows written out (the bits of the 4x4 product:
    its zeros add exactly nothing)."""
    e_roll, e_heading = wrap_angle(e_roll), wrap_angle(e_heading)
    sp, cp = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return (g_p * (e_roll + -st * e_heading), g_q * (cp * e_pitch + sp * ct * e_heading),
            g_r * (-sp * e_pitch + cp * ct * e_heading), g_a * e_speed)


def l1_distance(speed: float, period: float, damping: float,
                minimum: float = 0.0, maximum: float = np.inf) -> float:
    """L1 look-ahead distance [m] = damping * period * speed / pi, clamped (Park et al. 2004)."""
    return _clamp(damping * period * speed / math.pi, minimum, maximum)


def l1_acceleration(offset: float, angle_error: float, speed: float, l1: float,
                    damping: float) -> float:
    """L1 correction acceleration [m/s^2] toward a straight path, positive to the path's right.

    `offset` [m] is the aircraft's distance right of the path, `angle_error` [rad] its velocity
    direction minus the path direction (positive: pointing right of it), `speed` [m/s], `l1` [m].
    a = -4 damping^2 V^2 / L1 sin(eta), eta = asin(offset / L1) + angle_error clamped to +-pi/2.
    """
    eta1 = math.asin(_clamp(offset / l1, -1.0, 1.0))
    eta = _clamp(eta1 + angle_error, -math.pi / 2, math.pi / 2)
    return -4.0 * damping**2 * speed**2 / l1 * math.sin(eta)


def blend_weight(error: float, low: float, high: float) -> float:
    """Weight of L1 guidance in the blend: smoothstep of the position error `error` [m]."""
    s = _clamp((error - low) / (high - low), 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


@dataclass(frozen=True)
class OuterLoopCommand:
    """Result of the outer loop: eq. 2 targets, rate feed-forward and the inner-loop command.

    `targets` `[phi_d theta_d psi_d u_d]` (rad, m/s) after the blend; `rate_feed_forward`
    `[p q r]` [rad/s]; `command` `[p_c q_c r_c a_c]` (rad/s, m/s^2); `feed_forward` the
    reference controls (4,).
    """

    targets: np.ndarray
    rate_feed_forward: np.ndarray
    command: np.ndarray
    feed_forward: np.ndarray
    tracking: TrackingError


def outer_loop(settings: ControllerSettings, t: float, aircraft: FlightState,
               reference: Reference, throttle_excess: float = 0.0) -> OuterLoopCommand:
    """Eq. 2 state feedback on the blend of reference states and L1 guidance (module docstring).

    `throttle_excess`: the inner loop's last throttle command beyond its limits, unclamped minus
    clamped [-] (the energy-to-pitch term; 0 without it).

    Scalars are Python floats and math functions: the same IEEE operations as NumPy's on
    scalars, at a fraction of their call cost (the controller runs every FDM step).
    """
    s = settings
    x = aircraft.state
    phi, theta, psi, u = x[2:6].tolist()
    ref = reference.sample(t)
    tau = reference.closest_time(aircraft.position, t, s.path_window)
    path = reference.sample(tau)
    px, py, pz = aircraft.position.tolist()
    mx, my, mz = px - path.position[0], py - path.position[1], pz - path.position[2]
    cross_track = float(-math.sin(path.course) * mx + math.cos(path.course) * my)
    height = float(-mz)
    path_distance = math.sqrt(mx * mx + my * my + mz * mz)
    position_error = ref.position - aircraft.position
    ex, ey, ez = position_error.tolist()

    phi_d, theta_d, psi_d, u_d = ref.state[2:6].tolist()
    rate_ff = ref.state[6:9].copy()
    weight = 0.0
    if s.position_feedback:
        weight = blend_weight(path_distance, s.blend_low, s.blend_high)
        vx, vy, vz = aircraft.velocity.tolist()
        groundspeed = float(np.hypot(vx, vy))  # libm's hypot: math.hypot rounds otherwise
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        course = math.atan2(vy, vx)
        climb = math.atan2(-vz, groundspeed)
        lateral_fade = max(math.cos(path.flight_path), 0.0)
        l1_lateral = l1_distance(groundspeed, s.l1_period, s.l1_damping, s.l1_min, s.l1_max)
        l1_vertical = l1_distance(speed, s.l1_period, s.l1_damping, s.l1_min, s.l1_max)
        a_lateral = lateral_fade * l1_acceleration(
            cross_track, wrap_angle(course - path.course), groundspeed, l1_lateral,
            s.l1_damping)
        a_vertical = l1_acceleration(height, climb - path.flight_path, speed, l1_vertical,
                                     s.l1_damping)
        roll_correction = _clamp(math.atan(a_lateral / GRAVITY), -s.max_roll_correction,
                                 s.max_roll_correction)
        pitch_rate = _clamp(a_vertical / max(speed, 1.0), -s.max_pitch_rate_correction,
                            s.max_pitch_rate_correction)
        heading_rate = GRAVITY * math.tan(roll_correction) / max(groundspeed, 1.0)
        heading_aim = lateral_fade * _clamp(
            -math.asin(_clamp(cross_track / l1_lateral, -1.0, 1.0)), -s.max_heading_aim,
            s.max_heading_aim)
        climb_aim = _clamp(-math.asin(_clamp(height / l1_vertical, -1.0, 1.0)),
                           -s.max_climb_aim, s.max_climb_aim)
        phi_d = phi_d + weight * roll_correction
        theta_d = theta_d + weight * climb_aim
        psi_d = psi_d + weight * heading_aim
        # NumPy's product on purpose: BLAS fuses its multiply-adds, a written-out sum would not
        m3 = euler_rate_matrix(phi, theta)[:3, :3]
        rate_ff += weight * (m3 @ np.array([0.0, pitch_rate, heading_rate]))
        wx, wy, wz = ref.velocity.tolist()
        along = (wx * ex + wy * ey + wz * ez) / max(ref.speed, 1e-6)
        u_d = u_d + _clamp(s.along_track_gain * along, -s.max_speed_correction,
                           s.max_speed_correction)
        if s.energy_pitch_fraction and s.throttle_kp and throttle_excess:
            speed_rate = throttle_excess / s.throttle_kp
            theta_d += lateral_fade * _clamp(-s.energy_pitch_fraction * speed_rate / GRAVITY,
                                             -s.max_climb_aim, s.max_climb_aim)

    phi_d, psi_d = wrap_angle(phi_d), wrap_angle(psi_d)
    command = np.array(_state_feedback(
        s.gain_roll, s.gain_pitch, s.gain_heading, s.gain_speed, phi, theta,
        phi_d - phi, theta_d - theta, psi_d - psi, u_d - u))
    command[:3] += rate_ff
    state_error = ref.state - x
    state_error[ANGLE_COLUMNS] = [wrap_angle(a) for a in state_error[ANGLE_COLUMNS].tolist()]
    tracking = TrackingError(
        reference_time=float(t), path_time=tau, position_error=position_error,
        position_error_norm=math.sqrt(ex * ex + ey * ey + ez * ez),
        cross_track_error=cross_track, vertical_error=height, path_distance=path_distance,
        blend=weight, state_error=state_error)
    return OuterLoopCommand(targets=np.array([phi_d, theta_d, psi_d, u_d]),
                            rate_feed_forward=rate_ff, command=command,
                            feed_forward=ref.controls, tracking=tracking)


class PrimitiveTracker:
    """Closed-loop tracker of a reference trajectory (module docstring: the laws and signs).

    Holds the inner-loop integrators and the last throttle excess (the energy-to-pitch term);
    `reset` clears them. Deterministic: the output depends only on the settings and the
    sequence of calls.
    """

    # Sign from "more of the tracked quantity" to the control: elevator and rudder act inversely.
    _SIGNS = (-1.0, 1.0, -1.0, 1.0)

    def __init__(self, settings: ControllerSettings = DEFAULT_SETTINGS) -> None:
        self.settings = settings
        s = settings
        low = [-s.surface_limit] * 3 + [s.throttle_min]
        high = [s.surface_limit] * 3 + [s.throttle_max]
        span = [h - lo for lo, h in zip(low, high, strict=True)]
        bound = [span[0] / 2, span[1] / 2, span[2] / 2, span[3]]
        kp = (s.pitch_rate_kp, s.roll_rate_kp, s.yaw_rate_kp, s.throttle_kp)
        ki = (s.pitch_rate_ki, s.roll_rate_ki, s.yaw_rate_ki, s.throttle_ki)
        # per channel: sign, sign * kp, sign * ki, output limits, integrator bound
        self._channels = tuple(
            (g, g * p, g * i, lo, h, b)
            for g, p, i, lo, h, b in zip(self._SIGNS, kp, ki, low, high, bound, strict=True))
        self._integrator = [0.0] * 4
        self._throttle_excess = 0.0

    @property
    def integrator(self) -> np.ndarray:
        """Inner-loop integrator states [elevator, aileron, rudder, throttle] (a copy)."""
        return np.array(self._integrator)

    @property
    def throttle_excess(self) -> float:
        """The last throttle command beyond its limits, unclamped minus clamped [-]."""
        return self._throttle_excess

    def reset(self) -> None:
        """Clear the inner-loop integrators and the throttle excess (new flight)."""
        self._integrator = [0.0] * 4
        self._throttle_excess = 0.0

    def command(self, t: float, aircraft: FlightState,
                reference: Reference) -> tuple[np.ndarray, TrackingError]:
        """Controls (4,) `[elevator aileron rudder throttle]` at plan time `t` [s]; diagnostics."""
        outer = outer_loop(self.settings, t, aircraft, reference, self._throttle_excess)
        _, beta, _, _, _, _, p, q, r = aircraft.state.tolist()
        p_c, q_c, r_c, a_c = outer.command.tolist()
        error = (q_c - q, p_c - p, r_c - r + self.settings.sideslip_gain * beta, a_c)
        return self._inner_loop(error, outer.feed_forward.tolist()), outer.tracking

    def _inner_loop(self, error, feed_forward) -> np.ndarray:
        """PI with clamping anti-windup; `error` (4,) in the order of the controls.

        In the channel's own sense z = sign * integrator, the output stays inside its limits
        for z in [room_low, room_high]; an integration step may move z towards a bound but not
        past it, and is never pulled back by it (a proportional kick past the limit freezes z).
        """
        dt = self.settings.sample_period
        integrator, output = [], []
        for (sign, kp, ki, low, high, bound), e, ff, i in zip(
                self._channels, error, feed_forward, self._integrator, strict=True):
            old = sign * i
            trial = old + ki * e * dt
            proportional = ff + kp * e
            if sign > 0:
                room_high, room_low = sign * (high - proportional), sign * (low - proportional)
            else:
                room_high, room_low = sign * (low - proportional), sign * (high - proportional)
            new = (min(trial, max(old, room_high)) if trial > old
                   else max(trial, min(old, room_low)))
            i = min(max(sign * new, -bound), bound)
            integrator.append(i)
            output.append(min(max(proportional + sign * i, low), high))
        self._integrator = integrator
        self._throttle_excess = proportional + sign * i - output[-1]  # the last channel's
        return np.array(output)
