"""Minimum-time maneuvers of the Drift by direct collocation on the nonlinear 6-DOF model.

Optimal control for the agile primitive library (issue 13; the paper's library came from a
minimum-time SAC agent, Sec. IV.B). The dynamics are `mi_fdm.symbolic_model` (the CasADi twin of
`mi_fdm.model`, held to it at 1e-9 by a test) plus first-order actuators: surface and throttle
positions are states whose rates are the controls, bounded by `DriftParams.surface_rate_limit` and
`throttle_rate_limit`, positions bounded by the deflection limits, as the FDM's servos
(`mi_fdm.simulator`). One more state integrates the vertical (NED down) component of the angular
velocity, the heading turned without the gimbal lock of Euler angles, so that a 360 deg turn is
told apart from a 360 deg roll (both end at the quaternion -q).

Transcription: Radau IIA collocation of degree 3 on N equal intervals of free length T / N
(L-stable, so the fast roll and heave modes, ~ -55 1/s, do not limit the step), solved by IPOPT
(CasADi's `nlpsol`; Betts, "Practical Methods for Optimal Control", 2nd ed., ch. 4). Cost:
T (1 + w mean((rate / rate limit)^2)), minimum time with a small actuator-rate penalty that
regularises the bang-bang arcs. Constraints at every collocation point: alpha within
`alpha_margin` of the stall angle (`mi_fdm.model.stall_angle`), |beta| <= beta_max, airspeed
within limits, normal load factor within the structural limits (`LoadLimits`) less
`OptimizerSettings.load_margin` on both sides (the planned limits), altitude not below
the start minus `altitude_loss_max` (the altitude floor). Boundary conditions: the start trim's
state and controls; at the end the end trim's body velocity, rates, attitude up to a heading
(free, or given for reversals) and controls, so that the maneuver ends in the trim.

Frames: NED, the maneuver starts at north/east 0 with heading 0 at `altitude`; SI units, radians.
"""

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from mi_common.frames import euler_to_quat, quat_multiply, quat_to_euler
from mi_fdm.model import stall_angle
from mi_fdm.params import DRIFT, DriftParams
from mi_fdm.symbolic_model import SymbolicDrift
from mi_fdm.trim import Trim

N_RIGID, N_ACT = 13, 4
N_STATE = N_RIGID + N_ACT + 1  # rigid body, actuator positions, heading turned
TURNED = N_STATE - 1


@dataclass(frozen=True)
class LoadLimits:
    """Structural normal load factor limits of the Drift [g].

    +4 g / -1.5 g. No structural data of the Drift are published. A 250 g EPP foam glider with a
    single carbon spar (the Drift's construction) is rated by its class at 4-6 g; 4 g is the low
    end, kept because the wing joins the fuselage with a plastic tongue and the FPV payload
    (camera, battery) sits in a foam pod. Foam airframes are weaker in negative load (the spar is
    sized for positive bending, the wing is held down by one screw): -1.5 g. At 22 m/s 4 g needs
    CL 0.18 only (CL_max 1.04 gives ~22 g aerodynamically), so the structure, not the stall, is
    the binding limit of the agile library: a 4 g level turn at 22 m/s turns 100 deg/s.
    """

    positive: float = 4.0
    negative: float = -1.5

    def planned(self, margin: float) -> tuple[float, float]:
        """(negative, positive) limits [g] the optimiser plans for, `margin` [g] inside these."""
        return self.negative + margin, self.positive - margin


@dataclass(frozen=True)
class OptimizerSettings:
    """Transcription, limits and solver settings (angles [rad], speeds [m/s], times [s])."""

    intervals: int = 12
    degree: int = 3
    load: LoadLimits = field(default_factory=LoadLimits)
    # the optimiser plans this much inside `load` on both sides [g] (-0.9..3.4 g), because the
    # flown maneuver must stay within `load` and the tracker's feedback overshoots the optimum:
    # flown without a margin, up to 0.68 g above +4 g and 0.35 g below -1.5 g; with 0.4 g
    # still 0.74 g over (turn90 from 28 m/s, development trial)
    load_margin: float = 0.6
    alpha_margin: float = math.radians(3.0)  # below the stall angle, both signs
    beta_max: float = math.radians(15.0)
    airspeed_min: float = 10.0
    airspeed_max: float = 38.0
    altitude_loss_max: float = 40.0  # altitude floor: start altitude minus this [m]
    time_min: float = 0.4
    time_max: float = 25.0
    rate_weight: float = 0.02  # actuator-rate penalty relative to the time
    max_iter: int = 500
    tolerance: float = 1e-6
    max_cpu_time: float = 300.0  # [s] per solve, a safety net only: max_iter decides

    def __post_init__(self) -> None:
        if self.intervals < 2 or self.degree < 1:
            raise ValueError('need at least 2 intervals and degree 1')
        if not 0 < self.time_min < self.time_max:
            raise ValueError('need 0 < time_min < time_max')
        negative, positive = self.load.planned(self.load_margin)
        if self.load_margin < 0 or not negative < 1.0 < positive:
            raise ValueError(f'load_margin {self.load_margin:g} g leaves no room for 1 g flight '
                             f'within {self.load.negative:g}..{self.load.positive:g} g')


@dataclass(frozen=True)
class Keyframe:
    """A pose of the initial guess at fraction `at` of the maneuver: 3-2-1 Euler angles [rad]
    (or a quaternion), airspeed [m/s] and alpha [rad]."""

    at: float
    phi: float = 0.0
    theta: float = 0.0
    psi: float = 0.0
    airspeed: float = 22.0
    alpha: float = 0.02
    quaternion: tuple[float, float, float, float] | None = None

    def quat(self) -> np.ndarray:
        if self.quaternion is not None:
            return np.asarray(self.quaternion, float)
        return euler_to_quat(self.phi, self.theta, self.psi)


@dataclass(frozen=True)
class ManeuverProblem:
    """One maneuver to optimise, from trim `start` to trim `end`.

    heading: end heading relative to the start [rad] (None: free, as for trim transitions);
    turned: heading turned about the vertical, required when `heading` is given, within
    `turned_tolerance` (tells a 360 deg turn from a roll); end_east / end_up: lateral and vertical
    end offsets [m] (None: free); waypoints: (fraction, kind, value) path constraints at a node:
    'inverted' (body z axis at least `value` upwards), 'east_min' / 'east_max' [m],
    'up_min' / 'up_max' [m] (height over the start); guess: keyframes of the initial guess
    (None: blend the two trims); duration_guess [s].
    """

    name: str
    start: Trim
    end: Trim
    heading: float | None = None
    end_east: float | None = None
    end_up_min: float | None = None
    end_up_max: float | None = None
    waypoints: tuple[tuple[float, str, float], ...] = ()
    guess: tuple[Keyframe, ...] | None = None
    duration_guess: float = 2.0
    turned_tolerance: float = math.radians(25.0)


@dataclass(frozen=True)
class OptimizedTrajectory:
    """Solution at the collocation grid: time (M,) [s], rigid states (M, 13), actuator positions
    (M, 4) (piecewise linear in time), load factor (M,) [g]; IPOPT's status and cost."""

    name: str
    success: bool
    status: str
    iterations: int
    duration: float
    time: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    load_factor: np.ndarray
    solve_seconds: float

    def sample(self, period: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(time, states (K, 13), controls (K, 4)) resampled every `period` [s] by linear
        interpolation (quaternions renormalised); the controls are exact there."""
        t = np.arange(0.0, self.duration + 0.5 * period, period)
        t[-1] = min(t[-1], self.duration)
        states = np.column_stack([np.interp(t, self.time, self.states[:, i])
                                  for i in range(N_RIGID)])
        states[:, 6:10] /= np.linalg.norm(states[:, 6:10], axis=1, keepdims=True)
        controls = np.column_stack([np.interp(t, self.time, self.controls[:, i])
                                    for i in range(N_ACT)])
        return t, states, controls


def _quat_mul_sx(a, b):
    return ca.vertcat(a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
                      a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
                      a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
                      a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0])


def _scales(params: DriftParams) -> np.ndarray:
    """Typical magnitudes of the 18 states, so the scaled variables are O(1)."""
    return np.array([100.0, 100.0, 100.0, 20.0, 5.0, 5.0, 1.0, 1.0, 1.0, 1.0, 3.0, 3.0, 3.0,
                     params.elevator_limit, params.aileron_limit, params.rudder_limit,
                     params.throttle_max, 3.0])


class ManeuverOptimizer:
    """Builds the collocation NLP of one `OptimizerSettings` once per problem and solves it."""

    def __init__(self, settings: OptimizerSettings = OptimizerSettings(),
                 params: DriftParams = DRIFT) -> None:
        self.settings = settings
        self.params = params
        self.model = SymbolicDrift(params)
        self.alpha_max = stall_angle(params) - settings.alpha_margin
        self.scale = _scales(params)
        z, u = ca.SX.sym('z', N_STATE), ca.SX.sym('u', N_ACT)
        x, act = z[:N_RIGID], z[N_RIGID:N_RIGID + N_ACT]
        e0, e1, e2, e3 = x[6], x[7], x[8], x[9]
        turn_rate = (2 * (e1 * e3 - e2 * e0) * x[10] + 2 * (e2 * e3 + e1 * e0) * x[11]
                     + (e3 * e3 + e0 * e0 - e1 * e1 - e2 * e2) * x[12])
        self._f = ca.Function('f', [z, u], [ca.vertcat(self.model.derivative(x, act), u,
                                                       turn_rate)])
        self._n = ca.Function('n', [z], [self.model.load_factor(x, act)])
        self._tau = [0.0] + ca.collocation_points(settings.degree, 'radau')
        self._solvers: dict[tuple, ca.Function] = {}  # one NLP per problem structure

    def solve(self, problem: ManeuverProblem) -> OptimizedTrajectory:
        """Optimise `problem`; never raises for a failed solve (success False, IPOPT status)."""
        import time as _time

        s, P = self.settings, self.params
        N, d = s.intervals, s.degree
        tau = self._tau
        C = np.zeros((d + 1, d + 1))  # derivative of the Lagrange basis at the collocation points
        for j in range(d + 1):
            coeff = np.poly1d([1.0])
            for r in range(d + 1):
                if r != j:
                    coeff *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
            deriv = np.polyder(coeff)
            for r in range(d + 1):
                C[j, r] = deriv(tau[r])
        scale = self.scale
        # the trims enter as parameters, so problems of one structure share one solver
        prm = ca.SX.sym('p', 15)
        h0 = prm[0]
        end = problem.end
        p_value = np.concatenate([[-problem.start.state[2]], end.state[3:6], end.state[10:13],
                                  end.controls, end.state[6:10]])

        w, lbw, ubw, w0 = [], [], [], []
        g, lbg, ubg = [], [], []

        def var(name, n, lo, hi, guess):
            v = ca.SX.sym(name, n)
            w.append(v)
            lbw.extend(lo)
            ubw.extend(hi)
            w0.extend(guess)
            return v

        def con(expr, lo, hi):
            g.append(expr)
            n = expr.shape[0]
            lbg.extend([lo] * n if np.isscalar(lo) else lo)
            ubg.extend([hi] * n if np.isscalar(hi) else hi)

        guess_t, guess_z, guess_u, duration = initial_guess(problem, N, d, tau, P)
        T = var('T', 1, [s.time_min], [s.time_max], [duration])
        psi_f = var('psi_f', 1, [-4 * math.pi], [4 * math.pi],
                    [problem.heading if problem.heading is not None
                     else float(guess_z[-1, TURNED])])
        z_lo = -np.inf * np.ones(N_STATE)
        z_hi = np.inf * np.ones(N_STATE)
        z_lo[N_RIGID:N_RIGID + 3] = -np.array([P.elevator_limit, P.aileron_limit,
                                               P.rudder_limit]) / scale[N_RIGID:N_RIGID + 3]
        z_hi[N_RIGID:N_RIGID + 3] = -z_lo[N_RIGID:N_RIGID + 3]
        z_lo[N_RIGID + 3] = P.throttle_min / scale[N_RIGID + 3]
        z_hi[N_RIGID + 3] = P.throttle_max / scale[N_RIGID + 3]
        rate_lim = np.array([P.surface_rate_limit] * 3 + [P.throttle_rate_limit])

        z_start = np.concatenate([problem.start.state, problem.start.controls, [0.0]])
        nodes = []
        colloc = []
        controls = []
        Z = var('Z0', N_STATE, z_start / scale, z_start / scale, z_start / scale)
        nodes.append(Z)
        h = T / N
        path_points = []
        cost_rates = 0
        for k in range(N):
            U = var(f'U{k}', N_ACT, -rate_lim, rate_lim, guess_u[k])
            controls.append(U)
            cost_rates += ca.sumsqr(U / rate_lim)
            Zc = [var(f'Z{k}_{j}', N_STATE, z_lo, z_hi, guess_z[k * d + j] / scale)
                  for j in range(1, d + 1)]
            colloc.append(Zc)
            points = [Z] + Zc
            for j in range(1, d + 1):
                xp = sum(C[r, j] * points[r] for r in range(d + 1))
                con(h * self._f(points[j] * scale, U) / scale - xp, 0.0, 0.0)
                path_points.append(points[j] * scale)
            Z = var(f'Z{k + 1}', N_STATE, z_lo, z_hi, guess_z[(k + 1) * d] / scale)
            nodes.append(Z)
            con(Z - Zc[-1], 0.0, 0.0)  # Radau: the last collocation point is the interval end

        n_min, n_max = s.load.planned(s.load_margin)
        tan_a = math.tan(self.alpha_max)
        sin_b2 = math.sin(s.beta_max) ** 2
        for zz in path_points:
            uu, vv, ww = zz[3], zz[4], zz[5]
            v2 = uu * uu + vv * vv + ww * ww
            con(ca.vertcat(ww - tan_a * uu, -ww - tan_a * uu), -np.inf, 0.0)
            con(vv * vv - sin_b2 * v2, -np.inf, 0.0)
            con(v2, s.airspeed_min ** 2, s.airspeed_max ** 2)
            con(self._n(zz), n_min, n_max)
            con(-zz[2] - h0, -s.altitude_loss_max, np.inf)

        zf = nodes[-1] * scale
        con(zf[3:6] - prm[1:4], 0.0, 0.0)
        con(zf[10:13] - prm[4:7], 0.0, 0.0)
        con(zf[N_RIGID:N_RIGID + N_ACT] - prm[7:11], 0.0, 0.0)
        half = 0.5 * psi_f
        target = _quat_mul_sx(ca.vertcat(ca.cos(half), 0, 0, ca.sin(half)), prm[11:15])
        error = _quat_mul_sx(ca.vertcat(target[0], -target[1], -target[2], -target[3]),
                             zf[6:10])
        con(error[1:4], 0.0, 0.0)
        con(error[0], 0.5, np.inf)
        if problem.heading is not None:
            con(psi_f - problem.heading, 0.0, 0.0)
            con(zf[TURNED] - problem.heading, -problem.turned_tolerance,
                problem.turned_tolerance)
        if problem.end_east is not None:
            con(zf[1] - problem.end_east, 0.0, 0.0)
        if problem.end_up_min is not None:
            con(-zf[2] - h0, problem.end_up_min, np.inf)
        if problem.end_up_max is not None:
            con(-zf[2] - h0, -np.inf, problem.end_up_max)
        for at, kind, value in problem.waypoints:
            zk = nodes[min(N, max(1, int(round(at * N))))] * scale
            e0, e1, e2, e3 = zk[6], zk[7], zk[8], zk[9]
            if kind == 'inverted':  # NED z of the body z axis, -1 when upside down
                con(e3 * e3 + e0 * e0 - e1 * e1 - e2 * e2, -np.inf, -value)
            elif kind == 'east_min':
                con(zk[1], value, np.inf)
            elif kind == 'east_max':
                con(zk[1], -np.inf, value)
            elif kind == 'up_min':
                con(-zk[2] - h0, value, np.inf)
            elif kind == 'up_max':
                con(-zk[2] - h0, -np.inf, value)
            else:
                raise ValueError(f'unknown waypoint kind {kind!r}')

        cost = T * (1.0 + s.rate_weight * cost_rates / N)
        key = (problem.heading, problem.end_east, problem.end_up_min, problem.end_up_max,
               problem.waypoints, problem.turned_tolerance)
        solver = self._solvers.get(key)
        if solver is None:
            nlp = {'x': ca.vertcat(*w), 'f': cost, 'g': ca.vertcat(*g), 'p': prm}
            options = {'ipopt.print_level': 0, 'print_time': False, 'ipopt.sb': 'yes',
                       'ipopt.max_iter': s.max_iter, 'ipopt.tol': s.tolerance,
                       'ipopt.max_cpu_time': s.max_cpu_time, 'ipopt.mu_strategy': 'adaptive'}
            solver = self._solvers[key] = ca.nlpsol('maneuver', 'ipopt', nlp, options)
        started = _time.process_time()
        result = solver(x0=np.array(w0), lbx=np.array(lbw), ubx=np.array(ubw),
                        lbg=np.array(lbg), ubg=np.array(ubg), p=p_value)
        seconds = _time.process_time() - started
        stats = solver.stats()
        sol = np.asarray(result['x']).ravel()
        duration = float(sol[0])
        block = N_ACT + d * N_STATE + N_STATE
        grid = []
        offset = 2
        z0 = sol[offset:offset + N_STATE] * scale
        grid.append(z0)
        offset += N_STATE
        for _ in range(N):
            chunk = sol[offset:offset + block]
            for j in range(d):
                grid.append(chunk[N_ACT + j * N_STATE:N_ACT + (j + 1) * N_STATE] * scale)
            offset += block
        grid = np.array(grid)
        times = np.concatenate([[0.0], (np.arange(N)[:, None] + np.array(tau[1:])[None, :])
                                .ravel() * duration / N])
        load = np.array([float(self._n(z)) for z in grid])
        # actuator positions are exactly linear within an interval: sample them at the points
        return OptimizedTrajectory(
            name=problem.name,
            success=stats['return_status'] in ('Solve_Succeeded', 'Solved_To_Acceptable_Level'),
            status=str(stats['return_status']), iterations=int(stats['iter_count']),
            duration=duration, time=times, states=grid[:, :N_RIGID],
            controls=grid[:, N_RIGID:N_RIGID + N_ACT], load_factor=load,
            solve_seconds=float(seconds))


def _slerp(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    if np.dot(q0, q1) < 0:
        q1 = -q1
    dot = min(1.0, float(np.dot(q0, q1)))
    omega = math.acos(dot)
    if omega < 1e-9:
        return q0.copy()
    return (math.sin((1 - s) * omega) * q0 + math.sin(s * omega) * q1) / math.sin(omega)


def initial_guess(problem: ManeuverProblem, N: int, d: int, tau: list[float],
                  params: DriftParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Kinematic guess through the keyframes (or the two trims): times (N d + 1,), states
    (N d + 1, 18), actuator rates (N, 4) and duration [s]. Quaternions slerp between keyframes
    (sign kept continuous), body rates follow from the quaternion's derivative, positions
    integrate the NED velocity, controls blend the trims' controls."""
    start, end = problem.start, problem.end
    duration = problem.duration_guess
    if problem.guess is not None:
        frames = list(problem.guess)
    else:
        phi0, theta0, _ = quat_to_euler(start.state[6:10])
        phi1, theta1, _ = quat_to_euler(end.state[6:10])
        psi1 = problem.heading if problem.heading is not None else \
            0.5 * (start.turn_rate + end.turn_rate) * duration
        frames = [Keyframe(0.0, phi0, theta0, 0.0, start.airspeed, start.alpha),
                  Keyframe(1.0, phi1, theta1, psi1, end.airspeed, end.alpha)]
    # keep quaternion signs continuous along the keyframes
    quats = [frames[0].quat()]
    for f in frames[1:]:
        q = f.quat()
        quats.append(q if np.dot(quats[-1], q) >= 0 else -q)
    fractions = np.concatenate([[0.0], (np.arange(N)[:, None] + np.array(tau[1:])[None, :])
                                .ravel() / N])
    at = np.array([f.at for f in frames])
    z = np.zeros((len(fractions), N_STATE))
    for i, s in enumerate(fractions):
        k = min(len(frames) - 2, int(np.searchsorted(at, s, side='right')) - 1)
        k = max(k, 0)
        local = (s - at[k]) / (at[k + 1] - at[k])
        local = min(1.0, max(0.0, local))
        q = _slerp(quats[k], quats[k + 1], local)
        speed = (1 - local) * frames[k].airspeed + local * frames[k + 1].airspeed
        alpha = (1 - local) * frames[k].alpha + local * frames[k + 1].alpha
        z[i, 3:6] = speed * math.cos(alpha), 0.0, speed * math.sin(alpha)
        z[i, 6:10] = q
        smooth = s * s * (3 - 2 * s)
        z[i, N_RIGID:N_RIGID + N_ACT] = (1 - smooth) * start.controls + smooth * end.controls
    t = fractions * duration
    # body rates: omega = 2 conj(q) dq/dt
    dq = np.gradient(z[:, 6:10], t, axis=0)
    for i in range(len(t)):
        q = z[i, 6:10]
        conj = np.array([q[0], -q[1], -q[2], -q[3]])
        z[i, 10:13] = 2.0 * quat_multiply(conj, dq[i])[1:]
    z[0, 3:13] = start.state[3:13]
    z[-1, 3:6] = end.state[3:6]
    z[-1, 10:13] = end.state[10:13]
    # positions and heading turned
    velocity = np.array([_body_to_ned(z[i, 6:10]) @ z[i, 3:6] for i in range(len(t))])
    down_rate = np.array([(_body_to_ned(z[i, 6:10]) @ z[i, 10:13])[2] for i in range(len(t))])
    z[:, 0:3] = start.state[0:3] + np.vstack([
        np.zeros(3), np.cumsum(0.5 * (velocity[1:] + velocity[:-1]) * np.diff(t)[:, None],
                               axis=0)])
    z[:, 0:2] -= start.state[0:2]
    z[:, TURNED] = np.concatenate([[0.0], np.cumsum(0.5 * (down_rate[1:] + down_rate[:-1])
                                                    * np.diff(t))])
    z[0, N_RIGID:N_RIGID + N_ACT] = start.controls
    nodes = z[::d, N_RIGID:N_RIGID + N_ACT]
    rates = np.diff(nodes, axis=0) / (duration / N)
    limit = np.array([params.surface_rate_limit] * 3 + [params.throttle_rate_limit])
    return t, z, np.clip(rates, -limit, limit), duration


def _body_to_ned(q: np.ndarray) -> np.ndarray:
    e0, e1, e2, e3 = q
    return np.array([
        [e1 * e1 + e0 * e0 - e2 * e2 - e3 * e3, 2 * (e1 * e2 - e3 * e0), 2 * (e1 * e3 + e2 * e0)],
        [2 * (e1 * e2 + e3 * e0), e2 * e2 + e0 * e0 - e1 * e1 - e3 * e3, 2 * (e2 * e3 - e1 * e0)],
        [2 * (e1 * e3 - e2 * e0), 2 * (e2 * e3 + e1 * e0), e3 * e3 + e0 * e0 - e1 * e1 - e2 * e2],
    ])
