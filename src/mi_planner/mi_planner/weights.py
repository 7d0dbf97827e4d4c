"""The weights of eq. 1, w = t_x0 / x0, measured by closed-loop settling (paper Sec. III.A).

For each of the nine non-invariant states x = [alpha beta phi theta psi u p q r] the aircraft is
put in level cruise flight with that one state offset by a nominal x0 (the others at trim) and
flown closed loop (the mi_controller tracker on the mi_fdm model) back to equilibrium; t_x0 is the
settling time [s] and w = t_x0 / x0 [s per rad, s per m/s, s per rad/s], so w * (x_a - x_b) is
roughly the time to recover from a state jump of x_a - x_b.

Nominal offsets `DEFAULT_X0`: alpha, beta, theta 5 deg; phi, psi 15 deg; u 2 m/s; p, q, r
30 deg/s (small enough to stay linear near the 22 m/s cruise, large enough to be well above
sensor-level noise). The settling criterion belongs to the settling function (the controller's,
whose docstring is recorded as `criterion`); the one asked of it: the first time after which the
offset state stays within 10 % of x0 of its equilibrium value for the rest of the run.

Weights are stored in the connection library file's metadata (`weights`: x0, settling times,
w, source, criterion), so every connection file says which weights produced its t_ab.
"""

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mi_planner.errors import LibraryError
from mi_planner.library import STATE_NAMES

# settle(state_index, x0) -> settling time [s] of the closed loop from level cruise with eq. 1
# state `state_index` (order of STATE_NAMES) offset by x0 (rad, m/s or rad/s).
SettlingFunction = Callable[[int, float], float]

DEFAULT_X0 = (math.radians(5.0), math.radians(5.0), math.radians(15.0), math.radians(5.0),
              math.radians(15.0), 2.0, math.radians(30.0), math.radians(30.0),
              math.radians(30.0))

# Where the controller engineer's settling measurement lives.
SETTLING_MODULE = 'mi_controller.settling'
SETTLING_FUNCTION = 'settling_time'


class WeightsError(LibraryError):
    """The eq. 1 weights cannot be measured or read (no settling function, bad settling time)."""


@dataclass(frozen=True)
class ConnectionWeights:
    """Eq. 1 weights: x0 (9,) nominal offsets, settling_time (9,) [s], w = settling_time / x0.

    Order and units of STATE_NAMES: [alpha beta phi theta psi u p q r] in rad, m/s, rad/s.
    source: where the settling times came from; criterion: how settling was judged.
    """

    x0: tuple[float, ...]
    settling_time: tuple[float, ...]
    source: str
    criterion: str

    def __post_init__(self) -> None:
        for name, values in (('x0', self.x0), ('settling_time', self.settling_time)):
            if len(values) != len(STATE_NAMES):
                raise WeightsError(f'{name} has {len(values)} entries, expected '
                                   f'{len(STATE_NAMES)} ({" ".join(STATE_NAMES)})')
        for state, x0, t in zip(STATE_NAMES, self.x0, self.settling_time, strict=True):
            if not (math.isfinite(x0) and x0 > 0):
                raise WeightsError(f'nominal offset of {state} is {x0}, must be finite and > 0')
            if not (math.isfinite(t) and t >= 0):
                raise WeightsError(f'settling time of {state} is {t} s, must be finite and '
                                   '>= 0 (did the closed loop settle?)')

    @property
    def w(self) -> np.ndarray:
        """Weights (9,) [s per unit of each state]."""
        return np.asarray(self.settling_time) / np.asarray(self.x0)

    def to_meta(self) -> dict:
        """JSON-ready form (stored in the connection file's metadata)."""
        return {'states': list(STATE_NAMES), 'x0': list(self.x0),
                'settling_time': list(self.settling_time), 'w': self.w.tolist(),
                'source': self.source, 'criterion': self.criterion}

    @classmethod
    def from_meta(cls, meta: dict) -> 'ConnectionWeights':
        """Inverse of `to_meta`; raises WeightsError for a malformed entry."""
        try:
            if list(meta['states']) != list(STATE_NAMES):
                raise WeightsError(f'weights are for states {meta["states"]}, expected '
                                   f'{list(STATE_NAMES)}')
            return cls(x0=tuple(float(v) for v in meta['x0']),
                       settling_time=tuple(float(v) for v in meta['settling_time']),
                       source=str(meta['source']), criterion=str(meta['criterion']))
        except (KeyError, TypeError, ValueError) as error:
            raise WeightsError(f'malformed weights metadata ({error!r})') from None


def controller_settling_function() -> tuple[SettlingFunction, str, str]:
    """The controller's settling measurement: (function, source name, criterion text).

    Raises WeightsError when `mi_controller.settling.settling_time` is not available.
    """
    source = f'{SETTLING_MODULE}.{SETTLING_FUNCTION}'
    try:
        module = importlib.import_module(SETTLING_MODULE)
    except ImportError as error:
        raise WeightsError(f'cannot measure the eq. 1 weights: {SETTLING_MODULE} is not '
                           f'available ({error})') from None
    settle = getattr(module, SETTLING_FUNCTION, None)
    if not callable(settle):
        raise WeightsError(f'cannot measure the eq. 1 weights: {source} does not exist')
    criterion = (settle.__doc__ or '').strip().split('\n\n')[0] or 'not documented'
    return settle, source, ' '.join(criterion.split())


def measure_weights(settle: SettlingFunction | None = None,
                    x0: tuple[float, ...] = DEFAULT_X0, source: str = 'injected',
                    criterion: str = 'given by the injected settling function'
                    ) -> ConnectionWeights:
    """Measure t_x0 for each state with `settle(index, x0[index])` and return the weights.

    Without `settle`, the controller's closed-loop measurement is used (`source` and `criterion`
    are then taken from it).
    """
    if settle is None:
        settle, source, criterion = controller_settling_function()
    times = tuple(float(settle(i, float(offset))) for i, offset in enumerate(x0))
    return ConnectionWeights(x0=tuple(float(v) for v in x0), settling_time=times,
                             source=source, criterion=criterion)
