"""What every node reads of an aircraft state: the decoded AircraftState message."""

from dataclasses import dataclass

import numpy as np

from mi_common.errors import InvalidStateError


@dataclass(frozen=True)
class FlightState:
    """Position (3,) NED [m], inertial velocity (3,) NED [m/s], and the eq. 1 state (9,)
    `[alpha beta phi theta psi u p q r]` (rad, m/s, rad/s)."""

    position: np.ndarray
    velocity: np.ndarray
    state: np.ndarray

    def __post_init__(self) -> None:
        for name, size in (('position', 3), ('velocity', 3), ('state', 9)):
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != (size,):
                raise InvalidStateError(f'FlightState.{name} has shape {value.shape}, '
                                        f'expected ({size},)')
            if not np.isfinite(value).all():
                raise InvalidStateError(f'FlightState.{name} holds non-finite values: '
                                        f'{value.tolist()}')
            object.__setattr__(self, name, value)
