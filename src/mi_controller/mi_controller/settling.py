"""Closed-loop settling times of the nine eq. 1 states, for the maneuver-connection weights.

The paper (Sec. III.A) weighs the eq. 1 state distance by w_i = t_i / x0_i, t_i the time to settle
from a nominal offset x0_i back to an equilibrium. Measured here by simulation: the Drift starts
in the level trim at `airspeed` with one state offset by x0_i (all others at trim, the position on
the reference), and the tracker holds that trim (a straight level reference). Offsets in alpha
and beta rotate the body velocity at constant airspeed; u adds to the forward body velocity
(alpha = atan(w / u) moves slightly with it); phi, theta, psi rotate the attitude with the body
velocity; p, q, r add to the body rates.

Criterion: the settling time is the last time any of the nine state errors (reference minus
aircraft, angles wrapped) lies outside its band, band_i = `band_fraction` * x0_i, over a run of
`horizon` seconds. Position feedback is off by default (pure eq. 2 state feedback), because the
weights ask for the return to an equilibrium state, not to the original path; pass other
settings to include it.
"""

from dataclasses import replace

import numpy as np

from mi_common.frames import euler_to_quat, quat_to_euler
from mi_controller.controller import DEFAULT_SETTINGS, ControllerSettings
from mi_controller.errors import ControllerError
from mi_controller.scenarios import fly_closed_loop, reference_start, trim_transition_reference
from mi_fdm.params import DRIFT, DriftParams
from mi_fdm.trim import trim

STATE_NAMES = ('alpha', 'beta', 'phi', 'theta', 'psi', 'u', 'p', 'q', 'r')
DEG = np.pi / 180
# Nominal offsets x0 [rad, rad, rad, rad, rad, m/s, rad/s, rad/s, rad/s]: the size of the
# discontinuities a maneuver connection may introduce (a few degrees of flow angle, tens of
# degrees of attitude, a tenth of cruise speed, a fraction of the rates the maneuvers fly).
NOMINAL_OFFSETS = np.array([5 * DEG, 5 * DEG, 20 * DEG, 10 * DEG, 20 * DEG, 3.0,
                            60 * DEG, 30 * DEG, 30 * DEG])


def offset_state(state: np.ndarray, index: int, offset: float) -> np.ndarray:
    """The 13-state `state` with eq. 1 state `index` (0..8) moved by `offset` (module doc)."""
    x = np.array(state, dtype=float)
    if index in (0, 1):
        speed = np.linalg.norm(x[3:6])
        alpha = np.arctan2(x[5], x[3]) + (offset if index == 0 else 0.0)
        beta = np.arcsin(x[4] / speed) + (offset if index == 1 else 0.0)
        x[3:6] = speed * np.array([np.cos(alpha) * np.cos(beta), np.sin(beta),
                                   np.sin(alpha) * np.cos(beta)])
    elif index in (2, 3, 4):
        angles = list(quat_to_euler(x[6:10]))
        angles[index - 2] += offset
        x[6:10] = euler_to_quat(*angles)
    elif index == 5:
        x[3] += offset
    elif index in (6, 7, 8):
        x[10 + index - 6] += offset
    else:
        raise ControllerError(f'eq. 1 state index must be 0..8, got {index}')
    return x


def settling_time(index: int, offset: float | None = None, airspeed: float = 22.0,
                  band_fraction: float = 0.1, horizon: float = 20.0,
                  settings: ControllerSettings | None = None,
                  params: DriftParams = DRIFT) -> float:
    """Time [s] to settle from an offset in eq. 1 state `index` back to the level trim.

    `offset` defaults to NOMINAL_OFFSETS[index]; the band and horizon as in the module docstring.
    Raises ControllerError if the run has not settled `horizon / 4` before its end.
    """
    if not 0 <= index < 9:
        raise ControllerError(f'eq. 1 state index must be 0..8, got {index}')
    x0 = float(NOMINAL_OFFSETS[index] if offset is None else offset)
    if x0 == 0:
        raise ControllerError('the offset must not be zero')
    settings = replace(DEFAULT_SETTINGS, position_feedback=False) if settings is None \
        else settings
    level = trim(airspeed, params=params)
    reference = trim_transition_reference(level, level, 0.0, 0.0, horizon)
    start = offset_state(reference_start(reference), index, x0)
    run = fly_closed_loop(reference, start, level.controls, horizon, settings, params)
    bands = band_fraction * np.abs(np.where(np.arange(9) == index, x0, NOMINAL_OFFSETS))
    outside = np.flatnonzero(np.any(np.abs(run.state_error) > bands, axis=1))
    settled = 0.0 if outside.size == 0 else float(run.time[min(outside[-1] + 1,
                                                               len(run.time) - 1)])
    if settled > 0.75 * horizon:
        raise ControllerError(f'{STATE_NAMES[index]} offset {x0:g} did not settle within '
                              f'{0.75 * horizon:g} s (last outside its band at {settled:.2f} s)')
    return settled


def settling_times(airspeed: float = 22.0, band_fraction: float = 0.1, horizon: float = 20.0,
                   settings: ControllerSettings | None = None,
                   params: DriftParams = DRIFT) -> np.ndarray:
    """Settling times (9,) [s] from NOMINAL_OFFSETS, in eq. 1 order."""
    return np.array([settling_time(i, None, airspeed, band_fraction, horizon, settings, params)
                     for i in range(9)])
