"""Nonlinear 6-DOF rigid-body equations of the Drift with aerodynamics, stall, thrust and gravity.

Equations of Beard & McLain, "Small Unmanned Aircraft" (2012): translational and rotational
dynamics in body FRD axes (eq. 3.14-3.17, with their inertia constants Gamma_1..8), attitude as a
unit quaternion body-to-NED, scalar first (app. B, eq. B.3-B.5), so loops and barrel rolls have
no gimbal lock; aerodynamics of ch. 4 (eq. 4.6-4.16) with the sigmoid stall blend of the lift
curve towards the flat plate 2 sign(a) sin^2(a) cos(a) (eq. 4.9-4.10).

Wind (Beard & McLain sec. 4.4): the state's body velocity is inertial (relative to the ground);
the aerodynamics see the velocity relative to the air, u_r = u - R^T w_ned - gust_body, and the
relative rates p - p_g, q - q_g, r - r_g (`mi_fdm.air`); the kinematics and the rigid-body
equations keep the inertial velocity. The `*_air` kernels take one row of `mi_fdm.air.Air`,
[w_n w_e w_d u_g v_g w_g p_g q_g r_g], held over the step. `derivative`, `rk4_step` and
`state_derivative` are the still-air model (their arithmetic is that of the model before wind
came, bit for bit).

State (13,): [pn pe pd u v w e0 e1 e2 e3 p q r]; NED position [m], FRD velocity [m/s], quaternion,
FRD body rates [rad/s]. Controls (4,): [elevator aileron rudder throttle] in rad, rad, rad, 0..1.

The numba kernels take the parameters as one flat float64 array built once by `params_array`;
its layout is fixed here (`FIELDS`), so the compiled cache never sees a stale index.
"""

import dataclasses
import math

import numpy as np
from numba import njit

from mi_fdm.atmosphere import SEA_LEVEL_DENSITY, STANDARD_GRAVITY, density, gravity
from mi_fdm.params import DRIFT, DriftParams

FIELDS = (
    'mass', 'Ixx', 'Iyy', 'Izz', 'Ixz', 'wing_area', 'wing_span', 'wing_chord', 'oswald',
    'CL0', 'CL_alpha', 'CL_q', 'CL_de', 'CD0', 'CD_flat_plate', 'stall_alpha0', 'stall_sharpness',
    'Cm0', 'Cm_alpha', 'Cm_q', 'Cm_de',
    'CY_beta', 'CY_p', 'CY_r', 'CY_da', 'CY_dr',
    'Cl_beta', 'Cl_p', 'Cl_r', 'Cl_da', 'Cl_dr',
    'Cn_beta', 'Cn_p', 'Cn_r', 'Cn_da', 'Cn_dr',
    'thrust_to_weight', 'elevator_limit', 'aileron_limit', 'rudder_limit', 'throttle_min',
    'throttle_max', 'surface_rate_limit', 'throttle_rate_limit', 'ground_altitude',
)
_I = {name: index for index, name in enumerate(FIELDS)}
# Integer globals are compile-time constants for numba.
MASS, IXX, IYY, IZZ, IXZ = _I['mass'], _I['Ixx'], _I['Iyy'], _I['Izz'], _I['Ixz']
AREA, SPAN, CHORD, OSWALD = _I['wing_area'], _I['wing_span'], _I['wing_chord'], _I['oswald']
CL0, CLA, CLQ, CLDE = _I['CL0'], _I['CL_alpha'], _I['CL_q'], _I['CL_de']
CD0, CDFP, ALPHA0, SHARP = _I['CD0'], _I['CD_flat_plate'], _I['stall_alpha0'], \
    _I['stall_sharpness']
CM0, CMA, CMQ, CMDE = _I['Cm0'], _I['Cm_alpha'], _I['Cm_q'], _I['Cm_de']
CYB, CYP, CYR, CYDA, CYDR = (_I[k] for k in ('CY_beta', 'CY_p', 'CY_r', 'CY_da', 'CY_dr'))
CLB, CLP, CLR, CLDA, CLDR = (_I[k] for k in ('Cl_beta', 'Cl_p', 'Cl_r', 'Cl_da', 'Cl_dr'))
CNB, CNP, CNR, CNDA, CNDR = (_I[k] for k in ('Cn_beta', 'Cn_p', 'Cn_r', 'Cn_da', 'Cn_dr'))
TW = _I['thrust_to_weight']
DE_LIM, DA_LIM, DR_LIM = _I['elevator_limit'], _I['aileron_limit'], _I['rudder_limit']
DT_MIN, DT_MAX = _I['throttle_min'], _I['throttle_max']
SURF_RATE, THR_RATE, GROUND = _I['surface_rate_limit'], _I['throttle_rate_limit'], \
    _I['ground_altitude']


STILL_AIR = np.zeros(9)  # the air row of still air (read-only constant in the kernels)


def params_array(params: DriftParams = DRIFT) -> np.ndarray:
    """Flat float64 array of `params` in the `FIELDS` layout the numba kernels read."""
    names = {f.name for f in dataclasses.fields(params)}
    if names != set(FIELDS):
        raise ValueError(f'FIELDS out of date with DriftParams: {sorted(names ^ set(FIELDS))}')
    return np.array([getattr(params, name) for name in FIELDS], dtype=np.float64)


@njit(cache=True)
def air_data(x: np.ndarray) -> tuple[float, float, float]:
    """Airspeed [m/s], angle of attack alpha [rad], sideslip beta [rad] of state x (still air)."""
    return air_data_of(x[3], x[4], x[5])


@njit(cache=True)
def air_data_of(u: float, v: float, w: float) -> tuple[float, float, float]:
    """Airspeed [m/s], alpha [rad], beta [rad] of the air-relative FRD velocity (u, v, w)."""
    va = math.sqrt(u * u + v * v + w * w)
    alpha = math.atan2(w, u)
    beta = math.asin(min(1.0, max(-1.0, v / va))) if va > 0.0 else 0.0
    return va, alpha, beta


@njit(cache=True)
def stall_blend(alpha: float, P: np.ndarray) -> float:
    """Beard & McLain eq. 4.10 blending function sigma(alpha): 0 attached, 1 fully stalled."""
    m, a0 = P[SHARP], P[ALPHA0]
    lo = math.exp(-m * (alpha - a0))
    hi = math.exp(m * (alpha + a0))
    return (1.0 + lo + hi) / ((1.0 + lo) * (1.0 + hi))


@njit(cache=True)
def lift_drag_coefficients(alpha: float, P: np.ndarray) -> tuple[float, float]:
    """Static lift and drag coefficients CL(alpha), CD(alpha) [-] with the stall blend.

    Attached: CL0 + CL_alpha a, drag polar CD0 + CL^2 / (pi e AR). Stalled: flat plate,
    CL = 2 sign(a) sin^2 a cos a (eq. 4.9), CD = CD0 + CD_flat_plate sin^2 a, so drag rises
    through the stall to 2 at 90 deg.
    """
    sigma = stall_blend(alpha, P)
    aspect = P[SPAN] * P[SPAN] / P[AREA]
    cl_attached = P[CL0] + P[CLA] * alpha
    sa = math.sin(alpha)
    cl_plate = 2.0 * math.copysign(1.0, alpha) * sa * sa * math.cos(alpha)
    cd_attached = P[CD0] + cl_attached * cl_attached / (math.pi * P[OSWALD] * aspect)
    cd_plate = P[CD0] + P[CDFP] * sa * sa
    return ((1.0 - sigma) * cl_attached + sigma * cl_plate,
            (1.0 - sigma) * cd_attached + sigma * cd_plate)


@njit(cache=True)
def relative_motion(x: np.ndarray, air: np.ndarray) -> tuple[float, float, float, float,
                                                              float, float]:
    """Air-relative FRD velocity (u, v, w) [m/s] and rates (p, q, r) [rad/s] of state x in the
    air row `air` (9,): body velocity minus the NED wind turned into the body minus the body
    gust; body rates minus the gust rates."""
    e0, e1, e2, e3 = x[6], x[7], x[8], x[9]
    wn, we, wd = air[0], air[1], air[2]
    bu = (e1 * e1 + e0 * e0 - e2 * e2 - e3 * e3) * wn + 2.0 * (e1 * e2 + e3 * e0) * we \
        + 2.0 * (e1 * e3 - e2 * e0) * wd
    bv = 2.0 * (e1 * e2 - e3 * e0) * wn + (e2 * e2 + e0 * e0 - e1 * e1 - e3 * e3) * we \
        + 2.0 * (e2 * e3 + e1 * e0) * wd
    bw = 2.0 * (e1 * e3 + e2 * e0) * wn + 2.0 * (e2 * e3 - e1 * e0) * we \
        + (e3 * e3 + e0 * e0 - e1 * e1 - e2 * e2) * wd
    return (x[3] - bu - air[3], x[4] - bv - air[4], x[5] - bw - air[5],
            x[10] - air[6], x[11] - air[7], x[12] - air[8])


@njit(cache=True)
def _forces_moments(x: np.ndarray, c: np.ndarray, P: np.ndarray):
    """Body forces [N] and moments [N m] (FRD, about the CG): aerodynamic + thrust + gravity."""
    return _forces_moments_relative(x, c, P, x[3], x[4], x[5], x[10], x[11], x[12])


@njit(cache=True)
def _forces_moments_air(x: np.ndarray, c: np.ndarray, P: np.ndarray, air: np.ndarray):
    """`_forces_moments` in the air row `air` (9,) (module docstring)."""
    ur, vr, wr, pr, qr, rr = relative_motion(x, air)
    return _forces_moments_relative(x, c, P, ur, vr, wr, pr, qr, rr)


@njit(cache=True)
def _forces_moments_relative(x: np.ndarray, c: np.ndarray, P: np.ndarray, ur: float,
                             vr: float, wr: float, p: float, q: float, r: float):
    """Forces and moments of state x (attitude, altitude) with the aerodynamics of the
    air-relative FRD velocity (ur, vr, wr) [m/s] and rates (p, q, r) [rad/s]."""
    va, alpha, beta = air_data_of(ur, vr, wr)
    e0, e1, e2, e3 = x[6], x[7], x[8], x[9]
    de, da, dr, dt = c[0], c[1], c[2], c[3]
    h = -x[2]
    rho = density(h)
    S, b, ch = P[AREA], P[SPAN], P[CHORD]
    qs = 0.5 * rho * va * va * S  # dynamic pressure times area
    # Rate terms C_x (b p / 2 Va) times qbar S, written without the 1/Va so Va -> 0 is smooth.
    ks = 0.25 * rho * va * S

    cl, cd = lift_drag_coefficients(alpha, P)
    lift = qs * (cl + P[CLDE] * de) + ks * ch * P[CLQ] * q
    drag = qs * cd
    ca, sa = math.cos(alpha), math.sin(alpha)
    fx = -drag * ca + lift * sa
    fz = -drag * sa - lift * ca
    fy = qs * (P[CYB] * beta + P[CYDA] * da + P[CYDR] * dr) + ks * b * (P[CYP] * p + P[CYR] * r)
    ml = qs * b * (P[CLB] * beta + P[CLDA] * da + P[CLDR] * dr) \
        + ks * b * b * (P[CLP] * p + P[CLR] * r)
    # sin(alpha) instead of alpha keeps the moment continuous through alpha = +-pi (tail slides);
    # near trim the two agree to third order.
    mm = qs * ch * (P[CM0] + P[CMA] * sa + P[CMDE] * de) + ks * ch * ch * P[CMQ] * q
    mn = qs * b * (P[CNB] * beta + P[CNDA] * da + P[CNDR] * dr) \
        + ks * b * b * (P[CNP] * p + P[CNR] * r)

    fx += dt * P[TW] * P[MASS] * STANDARD_GRAVITY * rho / SEA_LEVEL_DENSITY

    mg = P[MASS] * gravity(h)
    fx += mg * 2.0 * (e1 * e3 - e2 * e0)
    fy += mg * 2.0 * (e2 * e3 + e1 * e0)
    fz += mg * (e3 * e3 + e0 * e0 - e1 * e1 - e2 * e2)
    return fx, fy, fz, ml, mm, mn


@njit(cache=True)
def derivative(x: np.ndarray, c: np.ndarray, P: np.ndarray, out: np.ndarray) -> None:
    """State derivative dx/dt (13,) of state x under controls c in still air, into out."""
    fx, fy, fz, ml, mm, mn = _forces_moments(x, c, P)
    rigid_body_derivative(x, fx, fy, fz, ml, mm, mn, P, out)


@njit(cache=True)
def derivative_air(x: np.ndarray, c: np.ndarray, P: np.ndarray, air: np.ndarray,
                   out: np.ndarray) -> None:
    """State derivative dx/dt (13,) of state x under controls c in the air row `air` (9,):
    aerodynamics of the air-relative motion, kinematics of the inertial (module docstring)."""
    fx, fy, fz, ml, mm, mn = _forces_moments_air(x, c, P, air)
    rigid_body_derivative(x, fx, fy, fz, ml, mm, mn, P, out)


@njit(cache=True)
def rigid_body_derivative(x: np.ndarray, fx: float, fy: float, fz: float, ml: float, mm: float,
                          mn: float, P: np.ndarray, out: np.ndarray) -> None:
    """dx/dt (13,) of a rigid body under body force [N] and moment about the CG [N m] (FRD).

    Flat, non-rotating Earth; mass and inertia (Ixx Iyy Izz Ixz, body symmetric in x-z) from P.
    The Drift's `derivative` calls it with its forces; mi_fdm.nesc with the NASA check cases'.
    """
    u, v, w = x[3], x[4], x[5]
    e0, e1, e2, e3 = x[6], x[7], x[8], x[9]
    p, q, r = x[10], x[11], x[12]
    m = P[MASS]
    jx, jy, jz, jxz = P[IXX], P[IYY], P[IZZ], P[IXZ]
    gam = jx * jz - jxz * jxz
    g1 = jxz * (jx - jy + jz) / gam
    g2 = (jz * (jz - jy) + jxz * jxz) / gam
    g3, g4, g8 = jz / gam, jxz / gam, jx / gam
    g5, g6 = (jz - jx) / jy, jxz / jy
    g7 = ((jx - jy) * jx + jxz * jxz) / gam

    # Position: body velocity rotated to NED.
    out[0] = (e1 * e1 + e0 * e0 - e2 * e2 - e3 * e3) * u + 2.0 * (e1 * e2 - e3 * e0) * v \
        + 2.0 * (e1 * e3 + e2 * e0) * w
    out[1] = 2.0 * (e1 * e2 + e3 * e0) * u + (e2 * e2 + e0 * e0 - e1 * e1 - e3 * e3) * v \
        + 2.0 * (e2 * e3 - e1 * e0) * w
    out[2] = 2.0 * (e1 * e3 - e2 * e0) * u + 2.0 * (e2 * e3 + e1 * e0) * v \
        + (e3 * e3 + e0 * e0 - e1 * e1 - e2 * e2) * w
    out[3] = r * v - q * w + fx / m
    out[4] = p * w - r * u + fy / m
    out[5] = q * u - p * v + fz / m
    out[6] = 0.5 * (-p * e1 - q * e2 - r * e3)
    out[7] = 0.5 * (p * e0 + r * e2 - q * e3)
    out[8] = 0.5 * (q * e0 - r * e1 + p * e3)
    out[9] = 0.5 * (r * e0 + q * e1 - p * e2)
    out[10] = g1 * p * q - g2 * q * r + g3 * ml + g4 * mn
    out[11] = g5 * p * r - g6 * (p * p - r * r) + mm / jy
    out[12] = g7 * p * q - g1 * q * r + g4 * ml + g8 * mn


@njit(cache=True)
def rk4_step(x: np.ndarray, c: np.ndarray, P: np.ndarray, dt: float, out: np.ndarray) -> None:
    """One classical RK4 step of length dt [s] with controls held; quaternion renormalised."""
    _rk4(x, c, P, STILL_AIR, False, dt, out)


@njit(cache=True)
def rk4_step_air(x: np.ndarray, c: np.ndarray, P: np.ndarray, air: np.ndarray, dt: float,
                 out: np.ndarray) -> None:
    """`rk4_step` with the air row `air` (9,) held over the step."""
    _rk4(x, c, P, air, True, dt, out)


@njit(cache=True)
def _stage(x: np.ndarray, c: np.ndarray, P: np.ndarray, air: np.ndarray, in_air: bool,
           out: np.ndarray) -> None:
    if in_air:
        derivative_air(x, c, P, air, out)
    else:
        derivative(x, c, P, out)


@njit(cache=True)
def _rk4(x: np.ndarray, c: np.ndarray, P: np.ndarray, air: np.ndarray, in_air: bool,
         dt: float, out: np.ndarray) -> None:
    k1 = np.empty(13)
    k2 = np.empty(13)
    k3 = np.empty(13)
    k4 = np.empty(13)
    xt = np.empty(13)
    _stage(x, c, P, air, in_air, k1)
    for i in range(13):
        xt[i] = x[i] + 0.5 * dt * k1[i]
    _stage(xt, c, P, air, in_air, k2)
    for i in range(13):
        xt[i] = x[i] + 0.5 * dt * k2[i]
    _stage(xt, c, P, air, in_air, k3)
    for i in range(13):
        xt[i] = x[i] + dt * k3[i]
    _stage(xt, c, P, air, in_air, k4)
    for i in range(13):
        out[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    norm = math.sqrt(out[6] * out[6] + out[7] * out[7] + out[8] * out[8] + out[9] * out[9])
    for i in range(6, 10):
        out[i] /= norm


def forces_and_moments(state: np.ndarray, controls: np.ndarray,
                       params: DriftParams = DRIFT) -> tuple[np.ndarray, np.ndarray]:
    """Total body force [N] and moment about the CG [N m], both FRD, shape (3,) each."""
    fx, fy, fz, ml, mm, mn = _forces_moments(np.asarray(state, np.float64),
                                             np.asarray(controls, np.float64),
                                             params_array(params))
    return np.array([fx, fy, fz]), np.array([ml, mm, mn])


def state_derivative(state: np.ndarray, controls: np.ndarray,
                     params: DriftParams = DRIFT, air: np.ndarray | None = None) -> np.ndarray:
    """dx/dt (13,) of the 13-state under the 4 controls (convenience wrapper of `derivative`);
    still air unless `air`, a row (9,) of `mi_fdm.air.Air`, is given."""
    out = np.empty(13)
    x = np.asarray(state, np.float64)
    c = np.asarray(controls, np.float64)
    if air is None:
        derivative(x, c, params_array(params), out)
    else:
        derivative_air(x, c, params_array(params), np.asarray(air, np.float64).reshape(9), out)
    return out


def stall_angle(params: DriftParams = DRIFT) -> float:
    """Critical angle of attack [rad]: where the blended lift curve CL(alpha) peaks."""
    P = params_array(params)
    grid = np.linspace(0.0, 0.6, 6001)
    cl = np.array([lift_drag_coefficients(a, P)[0] for a in grid])
    return float(grid[int(np.argmax(cl))])
