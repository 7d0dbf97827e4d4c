"""Numerical linearization of the Drift about a trim, in the paper's variables (eq. 3-4).

Central differences of the nonlinear model written with Euler angles instead of the quaternion,
x = [pn pe pd u v w phi theta psi p q r] (12,), u = [de da dr dT] (4,). Extraction: longitudinal
x = [u w q theta], inputs [de dT]; lateral x = [v p r phi], inputs [da dr] (Beard & McLain,
"Small Unmanned Aircraft", sec. 5.5, whose lateral set uses v instead of beta). Dimensional
derivatives follow the usual names: Z_w = d(dw/dt)/dw, M_de = d(dq/dt)/d(de), and so on.
"""

import math
from dataclasses import dataclass

import numpy as np

from mi_common.frames import euler_to_quat, quat_to_euler
from mi_fdm import paper_model
from mi_fdm.model import derivative, params_array
from mi_fdm.params import DRIFT, DriftParams
from mi_fdm.trim import Trim

LON_STATES = (3, 5, 10, 7)  # u w q theta in the Euler state
LON_INPUTS = (0, 3)  # de dT
LAT_STATES = (4, 9, 11, 6)  # v p r phi
LAT_INPUTS = (1, 2)  # da dr

# name: (subsystem, matrix, row, column, physical sign). Signs follow ControlSurfaces.msg:
# positive elevator pitches nose down, positive aileron rolls right, positive rudder yaws left.
DOMINANT = {
    'Z_w': ('lon', 'A', 1, 1, -1), 'M_w': ('lon', 'A', 2, 1, -1), 'M_q': ('lon', 'A', 2, 2, -1),
    'Y_v': ('lat', 'A', 0, 0, -1), 'L_p': ('lat', 'A', 1, 1, -1), 'N_r': ('lat', 'A', 2, 2, -1),
    'M_de': ('lon', 'B', 2, 0, -1), 'L_da': ('lat', 'B', 1, 0, 1), 'N_dr': ('lat', 'B', 2, 1, -1),
}
TOLERANCE = 0.30  # issue 3 point 3: |ours| within 30 % of |paper|


@dataclass(frozen=True)
class LinearModel:
    """x' = A x + B u about a trim: full (12, 12)/(12, 4) and the paper's 4-state subsystems."""

    A: np.ndarray
    B: np.ndarray
    A_lon: np.ndarray  # (4, 4) [u w q theta]
    B_lon: np.ndarray  # (4, 2) [de dT]
    A_lat: np.ndarray  # (4, 4) [v p r phi]
    B_lat: np.ndarray  # (4, 2) [da dr]


@dataclass(frozen=True)
class DerivativeCheck:
    """One dominant derivative against the paper: magnitude ratio and physical sign."""

    name: str
    ours: float
    paper: float
    ratio: float  # |ours| / |paper|
    sign_ok: bool
    passed: bool


def euler_state(state: np.ndarray) -> np.ndarray:
    """13-state (quaternion) -> 12-state with Euler angles [.. phi theta psi ..]."""
    x = np.asarray(state, dtype=np.float64)
    return np.concatenate((x[0:6], quat_to_euler(x[6:10]), x[10:13]))


def quaternion_state(x12: np.ndarray) -> np.ndarray:
    """12-state with Euler angles -> 13-state with the unit quaternion."""
    x = np.asarray(x12, dtype=np.float64)
    return np.concatenate((x[0:6], euler_to_quat(x[6], x[7], x[8]), x[9:12]))


def euler_derivative(x12: np.ndarray, controls: np.ndarray, P: np.ndarray) -> np.ndarray:
    """dx/dt of the 12-state: the model's derivative with Euler-angle kinematics (eq. 3.2)."""
    dx13 = np.empty(13)
    derivative(quaternion_state(x12), np.asarray(controls, np.float64), P, dx13)
    phi, theta = x12[6], x12[7]
    p, q, r = x12[9], x12[10], x12[11]
    s, c = math.sin(phi), math.cos(phi)
    euler_rates = (p + (q * s + r * c) * math.tan(theta), q * c - r * s,
                   (q * s + r * c) / math.cos(theta))
    return np.concatenate((dx13[0:6], euler_rates, dx13[10:13]))


def jacobians(x12: np.ndarray, controls: np.ndarray, params: DriftParams = DRIFT,
              step: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference Jacobians A = df/dx (12, 12), B = df/du (12, 4) at (x12, controls)."""
    P = params_array(params)
    x0 = np.asarray(x12, dtype=np.float64)
    u0 = np.asarray(controls, dtype=np.float64)

    def column(vector: np.ndarray, index: int, f) -> np.ndarray:
        h = step * max(1.0, abs(vector[index]))
        plus, minus = vector.copy(), vector.copy()
        plus[index] += h
        minus[index] -= h
        return (f(plus) - f(minus)) / (2.0 * h)

    A = np.column_stack([column(x0, i, lambda x: euler_derivative(x, u0, P)) for i in range(12)])
    B = np.column_stack([column(u0, j, lambda u: euler_derivative(x0, u, P)) for j in range(4)])
    return A, B


def linearize(trim: Trim, params: DriftParams = DRIFT) -> LinearModel:
    """Linear model about a trim, with the paper's longitudinal and lateral subsystems."""
    A, B = jacobians(euler_state(trim.state), trim.controls, params)
    return LinearModel(A=A, B=B,
                       A_lon=A[np.ix_(LON_STATES, LON_STATES)],
                       B_lon=B[np.ix_(LON_STATES, LON_INPUTS)],
                       A_lat=A[np.ix_(LAT_STATES, LAT_STATES)],
                       B_lat=B[np.ix_(LAT_STATES, LAT_INPUTS)])


def _entry(A_lon, B_lon, A_lat, B_lat, name: str) -> float:
    subsystem, matrix, row, col, _ = DOMINANT[name]
    table = {('lon', 'A'): A_lon, ('lon', 'B'): B_lon, ('lat', 'A'): A_lat, ('lat', 'B'): B_lat}
    return float(table[(subsystem, matrix)][row, col])


def check_dominant_derivatives(model: LinearModel) -> list[DerivativeCheck]:
    """The nine dominant derivatives of issue 3 point 3 against the paper's eq. 3-4."""
    checks = []
    for name, (*_, sign) in DOMINANT.items():
        ours = _entry(model.A_lon, model.B_lon, model.A_lat, model.B_lat, name)
        paper = _entry(paper_model.A_LON, paper_model.B_LON, paper_model.A_LAT,
                       paper_model.B_LAT, name)
        ratio = abs(ours) / abs(paper)
        sign_ok = math.copysign(1.0, ours) == sign
        checks.append(DerivativeCheck(name=name, ours=ours, paper=paper, ratio=ratio,
                                      sign_ok=sign_ok,
                                      passed=sign_ok and abs(ratio - 1.0) <= TOLERANCE))
    return checks


@dataclass(frozen=True)
class Modes:
    """Eigenvalues [1/s] of the classical modes of the two 4-state subsystems."""

    short_period: np.ndarray  # (2,) the fast longitudinal pair
    phugoid: np.ndarray  # (2,) the slow longitudinal pair
    roll: complex  # fastest lateral real root
    dutch_roll: np.ndarray  # (2,) the oscillatory lateral pair
    spiral: complex  # slowest lateral real root


def modes(A_lon: np.ndarray, A_lat: np.ndarray) -> Modes:
    """Sort the eigenvalues of A_lon and A_lat into the classical modes (by magnitude)."""
    lon = sorted(np.linalg.eigvals(A_lon), key=abs)
    lat = sorted(np.linalg.eigvals(A_lat), key=abs)
    complex_lat = [value for value in lat if abs(value.imag) > 1e-9]
    real_lat = [value for value in lat if abs(value.imag) <= 1e-9]
    if len(complex_lat) == 2:
        dutch = complex_lat
        spiral, roll = real_lat[0], real_lat[-1]
    else:  # all real: slowest spiral, fastest roll, the middle two the (overdamped) Dutch roll
        spiral, dutch, roll = lat[0], lat[1:3], lat[3]
    return Modes(short_period=np.array(lon[2:]), phugoid=np.array(lon[:2]), roll=roll,
                 dutch_roll=np.array(dutch), spiral=spiral)
