"""NASA NESC 6-DOF check cases 1-3 (NASA/TM-2015-218675) through our rigid-body equations.

The Engineering Safety Center's atmospheric check cases were flown by six simulation tools; their
time histories (repository nasa/simupy-flight, NESC_data/, extracts in data/nesc/, README there)
are the reference. Each case runs here through `mi_fdm.model.rigid_body_derivative`, the kernel the
Drift itself flies (quaternion kinematics, Beard & McLain eq. 3.14-3.17 with Gamma_1..8), with
ISA density and inverse-square gravity of `mi_fdm.atmosphere`, and the case's mass, inertia and
damping in place of the Drift's aerodynamics; RK4 at the Simulator's 0.01 s with the quaternion
renormalised as in `model.rk4_step`.

- case 1, dragless sphere dropped from 30,000 ft at the equator: no force but gravity;
- case 2, tumbling brick (US face brick, 5 lbm), no damping, initial inertial rates 10, 20 and
  30 deg/s;
- case 3, the same brick with rate damping Cl_p = Cm_q = Cn_r = -1 (b/2V, c/2V), no drag.

Tolerance (`tolerances`). The tools fly WGS-84 rotating with J2 gravity; ours is a flat,
non-rotating Earth. Over the cases' 30 s that difference allows, per sample at time t:

- Euler angles. Theirs are relative to the local NED frame, which turns with the Earth,
  omega_e = 7.292115e-5 rad/s about the polar axis (local north at the equator), by
  delta = omega_e t (0.125 deg at 30 s; case 1 shows it alone as roll); transport rate
  v_horizontal / R is below 1e-7 rad/s here (a body dropped at the equator drifts 6 m east in
  30 s). A frame rotation delta changes theta by at most delta and phi, psi by at most
  delta / |cos theta| (rows of the Euler-rate matrix, Beard & McLain eq. 3.3). Allowed:
  delta (1 / |cos theta| for phi and psi), plus the rate allowance below integrated over t.
- Body rates. The columns are rates relative to inertial space, the quantity our non-rotating
  frame integrates, and Euler's equations carry no Earth term; the damping of case 3 acts on
  air-relative rates, which differ by omega_e, so the tools' rates decay to omega_e's body
  components, not to zero. Allowed: omega_e (0.0042 deg/s), and for case 3 the damping's change
  through airspeed and density: gravity below (0.3 % of g) changes V by as much and altitude
  changes density by dh / 9 km, together under 0.5 %; its effect is computed by flying the
  case with the damping scaled by 1 +- 0.005 (`_damping_sensitivity`).
- Altitude. Theirs falls under J2 gravitation less the centrifugal omega_e^2 r (both vertical
  at the equator), ours under g0 (R / (R + h))^2 with ISA's R: the difference dg(h) is
  0.026 m/s^2 (0.27 %) over the fall, so dh(t) <= 0.5 (max|dg| + SECOND_ORDER) t^2 (11.9 m at
  30 s). SECOND_ORDER = 1e-4 m/s^2 covers what the first-order account leaves out: the Coriolis
  term 2 omega_e x v is horizontal for a vertical fall, but the eastward drift it causes
  (0.4 m/s) brings 2 omega_e v_east = 6e-5 m/s^2 back into the vertical, and the tools'
  printed local gravity differs from the J2 formula here by 4e-5 m/s^2.
- The mean of the tools is itself known only to their spread (in case 2, one tool's roll
  angle differs from the others' by 3.7 deg at 30 s): max_i |tool_i - mean| is added, plus a
  floor of 1e-3 deg, deg/s and m for the printed digits and our RK4.
"""

import csv
import math
from dataclasses import dataclass
from importlib import resources

import numpy as np
from numba import njit

from mi_fdm.atmosphere import EARTH_RADIUS, STANDARD_GRAVITY, density, gravity
from mi_fdm.errors import FdmError
from mi_fdm.model import params_array, rigid_body_derivative
from mi_fdm.params import DriftParams
from mi_fdm.simulator import observe_state

FOOT = 0.3048  # [m]
SLUG = 14.59390294  # [kg]
EARTH_RATE = 7.292115e-5  # [rad/s] WGS-84
WGS84_A = 6378137.0  # [m] equatorial radius
WGS84_MU = 3.986004418e14  # [m^3/s^2]
WGS84_J2 = 1.08262998905e-3  # [-]
DURATION = 30.0  # [s]
DT = 0.01  # [s] the Simulator's step
FLOOR = 1e-3  # [deg, deg/s, m]
SECOND_ORDER = 1e-4  # [m/s^2] vertical terms beyond dg (docstring)
DAMPING_CHANGE = 0.005  # [-] relative change of case 3's damping (gravity and density)
SIGNALS = ('altitude_m', 'phi_deg', 'theta_deg', 'psi_deg', 'p_deg_s', 'q_deg_s', 'r_deg_s')
ANGLES = ('phi_deg', 'theta_deg', 'psi_deg')
RATES = ('p_deg_s', 'q_deg_s', 'r_deg_s')


class ReferenceDataError(FdmError):
    """A committed reference extract is missing or unreadable."""


@dataclass(frozen=True)
class CheckCase:
    """One NESC atmospheric check case: body, damping and initial condition (SI, rad)."""

    number: int
    title: str
    mass: float  # [kg]
    inertia: tuple[float, float, float]  # [kg m^2] Ixx Iyy Izz (no products of inertia)
    area: float  # [m^2] reference area of the damping model
    span: float  # [m] lateral reference length b
    chord: float  # [m] longitudinal reference length c
    damping: tuple[float, float, float]  # Cl_p, Cm_q, Cn_r [-] (per p b/2V, q c/2V, r b/2V)
    rates: tuple[float, float, float]  # [rad/s] initial inertial body rates
    altitude: float = 30000.0 * FOOT  # [m]


_BRICK_MASS = 0.155404754 * SLUG  # 5 lbm (brick_inertia.dml)
_BRICK_INERTIA = tuple(i * SLUG * FOOT ** 2 for i in (0.00189422, 0.006211019, 0.007194665))
_BRICK = dict(mass=_BRICK_MASS, inertia=_BRICK_INERTIA, area=0.22222 * FOOT ** 2,
              span=FOOT / 3.0, chord=2.0 * FOOT / 3.0,
              rates=tuple(math.radians(r) for r in (10.0, 20.0, 30.0)))
CASES = {
    1: CheckCase(1, 'dragless sphere', mass=_BRICK_MASS, inertia=(1.0, 1.0, 1.0), area=0.0,
                 span=1.0, chord=1.0, damping=(0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0)),
    2: CheckCase(2, 'tumbling brick, no damping', damping=(0.0, 0.0, 0.0), **_BRICK),
    3: CheckCase(3, 'tumbling brick, damping', damping=(-1.0, -1.0, -1.0), **_BRICK),
}


@njit(cache=True)
def _case_derivative(x: np.ndarray, K: np.ndarray, P: np.ndarray, out: np.ndarray) -> None:
    """Gravity and rate damping of a check case (K = [S b c Cl_p Cm_q Cn_r]), rigid body of P."""
    h = -x[2]
    va = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5])
    ks = 0.25 * density(h) * va * K[0]  # qbar S / (2 V), as the Drift's rate terms
    ml = ks * K[1] * K[1] * K[3] * x[10]
    mm = ks * K[2] * K[2] * K[4] * x[11]
    mn = ks * K[1] * K[1] * K[5] * x[12]
    e0, e1, e2, e3 = x[6], x[7], x[8], x[9]
    mg = P[0] * gravity(h)  # P[MASS]; MASS is index 0 of model.FIELDS
    fx = mg * 2.0 * (e1 * e3 - e2 * e0)
    fy = mg * 2.0 * (e2 * e3 + e1 * e0)
    fz = mg * (e3 * e3 + e0 * e0 - e1 * e1 - e2 * e2)
    rigid_body_derivative(x, fx, fy, fz, ml, mm, mn, P, out)


@njit(cache=True)
def _fly_case(x0: np.ndarray, K: np.ndarray, P: np.ndarray, dt: float,
              states: np.ndarray) -> None:
    """RK4 from x0 into states (n, 13), as model.rk4_step (quaternion renormalised)."""
    k1, k2, k3, k4, xt = np.empty(13), np.empty(13), np.empty(13), np.empty(13), np.empty(13)
    states[0] = x0
    for n in range(states.shape[0] - 1):
        x, out = states[n], states[n + 1]
        _case_derivative(x, K, P, k1)
        for i in range(13):
            xt[i] = x[i] + 0.5 * dt * k1[i]
        _case_derivative(xt, K, P, k2)
        for i in range(13):
            xt[i] = x[i] + 0.5 * dt * k2[i]
        _case_derivative(xt, K, P, k3)
        for i in range(13):
            xt[i] = x[i] + dt * k3[i]
        _case_derivative(xt, K, P, k4)
        for i in range(13):
            out[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        norm = math.sqrt(out[6] ** 2 + out[7] ** 2 + out[8] ** 2 + out[9] ** 2)
        for i in range(6, 10):
            out[i] /= norm


def fly_case(case: CheckCase, times: np.ndarray, damping_scale: float = 1.0) -> dict:
    """Our time histories of `case` at `times` [s] (multiples of DT), columns as SIGNALS."""
    ixx, iyy, izz = case.inertia
    P = params_array(DriftParams(mass=case.mass, Ixx=ixx, Iyy=iyy, Izz=izz, Ixz=0.0))
    K = np.array([case.area, case.span, case.chord,
                  *(damping_scale * d for d in case.damping)])
    x0 = np.zeros(13)
    x0[2] = -case.altitude
    x0[6] = 1.0
    x0[10:13] = case.rates
    steps = int(round(float(np.max(times)) / DT))
    states = np.empty((steps + 1, 13))
    _fly_case(x0, K, P, DT, states)
    out = {name: [] for name in SIGNALS}
    for t in times:
        o = observe_state(states[int(round(t / DT))], float(t))
        for name, value in zip(SIGNALS, (-o.position_ned[2], *np.degrees(
                (o.phi, o.theta, o.psi, o.p, o.q, o.r))), strict=True):
            out[name].append(value)
    return {name: np.array(values) for name, values in out.items()}


@dataclass(frozen=True)
class Reference:
    """The published tools' histories of one case: time [s] and per signal (tools, times)."""

    times: np.ndarray
    tools: tuple[str, ...]
    values: dict  # signal -> (n_tools, n_times), NaN where a tool did not publish it

    def mean(self, name: str) -> np.ndarray:
        """Mean of the tools (angles averaged as offsets from the first tool, wrapped)."""
        v = self.values[name]
        if name in ANGLES:
            base = _first_finite(v)
            return _wrap(base + np.nanmean(_wrap(v - base), axis=0))
        return np.nanmean(v, axis=0)

    def spread(self, name: str) -> np.ndarray:
        """Largest distance of a tool from the mean, per time."""
        d = self.values[name] - self.mean(name)
        return np.nanmax(np.abs(_wrap(d) if name in ANGLES else d), axis=0)


def _wrap(angle_deg: np.ndarray) -> np.ndarray:
    return (np.asarray(angle_deg) + 180.0) % 360.0 - 180.0


def _first_finite(v: np.ndarray) -> np.ndarray:
    for row in v:
        if np.all(np.isfinite(row)):
            return row
    raise ReferenceDataError('no tool publishes this signal')


def load_reference(number: int) -> Reference:
    """The committed extract data/nesc/atmos_0N.csv (every 0.5 s, SI metres, degrees)."""
    name = f'atmos_{number:02d}.csv'
    try:
        text = resources.files('mi_fdm').joinpath('data', 'nesc', name).read_text()
    except OSError as error:
        raise ReferenceDataError(f'NESC extract {name}: {error}') from error
    rows = list(csv.DictReader(text.splitlines()))
    tools = tuple(sorted({row['tool'] for row in rows}))
    times = np.array(sorted({float(row['time_s']) for row in rows}))
    index = {t: k for k, t in enumerate(times)}
    values = {name: np.full((len(tools), len(times)), np.nan) for name in SIGNALS}
    for row in rows:
        i, k = tools.index(row['tool']), index[float(row['time_s'])]
        for signal in SIGNALS:
            values[signal][i, k] = float(row[signal])
    return Reference(times=times, tools=tools, values=values)


def gravity_difference(altitudes: np.ndarray) -> np.ndarray:
    """Ours minus the tools' vertical acceleration at the equator [m/s^2] at altitudes [m]:
    inverse-square ISA gravity against J2 gravitation less the centrifugal term."""
    r = WGS84_A + np.asarray(altitudes)
    theirs = WGS84_MU / r ** 2 * (1.0 + 1.5 * WGS84_J2 * (WGS84_A / r) ** 2) - EARTH_RATE ** 2 * r
    ours = STANDARD_GRAVITY * (EARTH_RADIUS / (EARTH_RADIUS + np.asarray(altitudes))) ** 2
    return ours - theirs


def _damping_sensitivity(case: CheckCase, times: np.ndarray, ours: dict) -> dict:
    if not any(case.damping):
        return {name: np.zeros_like(times) for name in SIGNALS}
    worst = {name: np.zeros_like(times) for name in SIGNALS}
    for scale in (1.0 - DAMPING_CHANGE, 1.0 + DAMPING_CHANGE):
        other = fly_case(case, times, scale)
        for name in SIGNALS:
            d = other[name] - ours[name]
            worst[name] = np.maximum(worst[name], np.abs(_wrap(d) if name in ANGLES else d))
    return worst


def tolerances(case: CheckCase, reference: Reference, ours: dict) -> dict:
    """Allowed |ours - mean of the tools| per signal and time (module docstring)."""
    t = reference.times
    delta = np.degrees(EARTH_RATE * t)  # [deg] turn of the tools' NED frame
    rate = math.degrees(EARTH_RATE)  # [deg/s]
    fall = np.linspace(case.altitude, case.altitude - 0.5 * STANDARD_GRAVITY * DURATION ** 2, 50)
    dg = float(np.max(np.abs(gravity_difference(fall))))
    damping = _damping_sensitivity(case, t, ours)
    secant = 1.0 / np.maximum(np.abs(np.cos(np.radians(ours['theta_deg']))), 1e-3)
    allowed = {
        'altitude_m': 0.5 * (dg + SECOND_ORDER) * t ** 2 + damping['altitude_m'],
        'theta_deg': delta + rate * t + damping['theta_deg'],
        'phi_deg': (delta + rate * t) * secant + damping['phi_deg'],
        'psi_deg': (delta + rate * t) * secant + damping['psi_deg'],
    }
    for name in RATES:
        allowed[name] = rate + damping[name]
    return {name: allowed[name] + np.nan_to_num(reference.spread(name)) + FLOOR
            for name in SIGNALS}


@dataclass(frozen=True)
class SignalCheck:
    """One signal of one case: |ours - mean| against its tolerance at the tightest sample."""

    case: int
    signal: str
    max_error: float  # [deg, deg/s or m] largest |ours - mean| over the 30 s
    error: float  # |ours - mean| at the sample of the largest error / tolerance
    tolerance: float  # the tolerance there
    worst_ratio: float  # max over time of |error| / tolerance
    worst_time: float  # [s] that sample

    @property
    def passed(self) -> bool:
        return self.worst_ratio <= 1.0


@dataclass(frozen=True)
class CaseResult:
    """Our histories, the tools' mean and the tolerance of one case (dicts of signal -> array)."""

    case: CheckCase
    reference: Reference
    ours: dict
    mean: dict
    tolerance: dict
    checks: tuple[SignalCheck, ...]


def check_case(number: int) -> CaseResult:
    """Fly case `number` (1, 2 or 3) and compare every published signal with the tools' mean."""
    case = CASES[number]
    reference = load_reference(number)
    ours = fly_case(case, reference.times)
    tolerance = tolerances(case, reference, ours)
    mean, checks = {}, []
    for name in SIGNALS:
        mean[name] = reference.mean(name)
        error = ours[name] - mean[name]
        error = np.abs(_wrap(error) if name in ANGLES else error)
        ratio = error / tolerance[name]
        k = int(np.nanargmax(ratio))
        checks.append(SignalCheck(number, name, float(np.nanmax(error)), float(error[k]),
                                  float(tolerance[name][k]), float(ratio[k]),
                                  float(reference.times[k])))
    return CaseResult(case, reference, ours, mean, tolerance, tuple(checks))
