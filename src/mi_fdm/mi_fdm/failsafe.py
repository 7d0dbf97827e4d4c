"""The FDM's failsafe when commands stop: hold the last command, then a wings-level safe trim.

After `command_timeout` [s sim] without an accepted command the FDM keeps the last command for
`hold` [s sim] (a short gap in the command stream should not jolt the aircraft), then flies its
own level trim (the start trim of the FDM node, 22 m/s by default) with a wings-leveller and a
pitch hold on top, so that a banked or pitched aircraft returns to straight and level flight:

    aileron  = aileron_trim  - k_phi (phi - 0)       - k_p p
    elevator = elevator_trim + k_theta (theta - theta_trim) + k_q q

(signs of mi_interfaces/ControlSurfaces: positive aileron rolls right wing down, positive
elevator pitches nose down). Rudder and throttle stay at their trim values.
"""

import enum
from dataclasses import dataclass

import numpy as np

from mi_fdm.errors import FdmError


class FailsafePhase(enum.Enum):
    """What the FDM flies: the commands, the held last command, or the safe trim."""

    COMMANDED = 'commanded'
    HOLD = 'hold'
    SAFE_TRIM = 'safe_trim'


@dataclass(frozen=True)
class FailsafeSettings:
    """Timing [s sim] and the gains of the safe-trim attitude hold (rad per rad, per rad/s)."""

    command_timeout: float = 0.5
    hold: float = 1.0
    k_phi: float = 0.5
    k_p: float = 0.05
    k_theta: float = 0.5
    k_q: float = 0.05

    def __post_init__(self) -> None:
        for name in ('command_timeout', 'hold'):
            if not getattr(self, name) >= 0.0:
                raise FdmError(f'failsafe {name} must be >= 0 s, got {getattr(self, name)}')


def failsafe_phase(settings: FailsafeSettings, silence: float) -> FailsafePhase:
    """The phase after `silence` [s sim] without an accepted command."""
    if silence <= settings.command_timeout:
        return FailsafePhase.COMMANDED
    if silence <= settings.command_timeout + settings.hold:
        return FailsafePhase.HOLD
    return FailsafePhase.SAFE_TRIM


def safe_trim_controls(settings: FailsafeSettings, trim_controls: np.ndarray,
                       trim_theta: float, phi: float, theta: float, p: float,
                       q: float) -> np.ndarray:
    """[elevator aileron rudder throttle] of the safe trim at roll phi, pitch theta [rad] and
    body rates p, q [rad/s] (FRD); trim_controls (4,) and trim_theta [rad] of the level trim."""
    controls = np.array(trim_controls, dtype=float)
    controls[0] += settings.k_theta * (theta - trim_theta) + settings.k_q * q
    controls[1] -= settings.k_phi * phi + settings.k_p * p
    return controls
