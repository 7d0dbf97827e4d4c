"""The weights of eq. 1, w = t_x0 / x0, measured by closed-loop settling (paper Sec. III.A).

For each of the nine non-invariant states x = [alpha beta phi theta psi u p q r], t_x0 is the
time [s] the closed loop (the mi_controller tracker on the mi_fdm Drift model) takes to settle
back to the level trim after that one state is offset by its nominal x0; w = t_x0 / x0 [s per
rad, s per m/s, s per rad/s], so w * (x_a - x_b) is roughly the time to recover from a state
jump of x_a - x_b.

The measurement is `mi_controller.settling.settling_time`, and x0 its `NOMINAL_OFFSETS`
(alpha, beta 5 deg; phi 20 deg; theta 10 deg; psi 20 deg; u 3 m/s; p 60 deg/s; q, r 30 deg/s).
Settling criterion (`WeightSettings`): the last time any of the nine state errors lies outside
band_fraction * x0_i (default 10 %) in a `horizon` (20 s) run from the level trim at `airspeed`
(22 m/s), pure eq. 2 state feedback. Tests inject other settling functions.

The weights are stored in the connection library file's metadata (`weights`: x0, settling times,
w, source, criterion), so every connection file says which weights produced its t_ab.
"""

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mi_fdm.errors import MiError
from mi_planner.errors import LibraryError
from mi_planner.library import STATE_NAMES

# settle(state_index, x0) -> settling time [s] of the closed loop after eq. 1 state
# `state_index` (order of STATE_NAMES) is offset by x0 (rad, m/s or rad/s).
SettlingFunction = Callable[[int, float], float]


@dataclass(frozen=True)
class WeightSettings:
    """The settling run: level trim airspeed [m/s], band as a fraction of x0, run length [s]."""

    airspeed: float = 22.0
    band_fraction: float = 0.1
    horizon: float = 20.0


class WeightsError(LibraryError):
    """The eq. 1 weights cannot be measured or read (run not settled, bad values, bad metadata)."""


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


def controller_settling(settings: WeightSettings = WeightSettings()
                        ) -> tuple[SettlingFunction, str, str]:
    """The controller's closed-loop settling measurement: (function, source, criterion text)."""
    from mi_controller import settling  # the FDM and its JIT come with it: only when measuring

    def settle(index: int, x0: float) -> float:
        return settling.settling_time(index, x0, airspeed=settings.airspeed,
                                      band_fraction=settings.band_fraction,
                                      horizon=settings.horizon)

    criterion = (f'last time any of the nine eq. 1 state errors is outside '
                 f'{settings.band_fraction:g} x0_i, closed loop from the '
                 f'{settings.airspeed:g} m/s level trim over {settings.horizon:g} s '
                 '(pure eq. 2 state feedback)')
    return settle, 'mi_controller.settling.settling_time', criterion


def measure_weights(settle: SettlingFunction | None = None,
                    x0: tuple[float, ...] | None = None, source: str = 'injected',
                    criterion: str = 'given by the injected settling function',
                    settings: WeightSettings = WeightSettings()) -> ConnectionWeights:
    """Measure t_x0 for each state with `settle(index, x0[index])` and return the weights.

    Without `settle`, the controller's closed-loop measurement (`controller_settling(settings)`)
    is used, with its source and criterion. x0 defaults to the controller's NOMINAL_OFFSETS.
    A run that does not settle raises WeightsError.
    """
    if settle is None:
        settle, source, criterion = controller_settling(settings)
    if x0 is None:
        from mi_controller.settling import NOMINAL_OFFSETS
        x0 = tuple(NOMINAL_OFFSETS)
    x0 = tuple(float(v) for v in x0)
    if len(x0) != len(STATE_NAMES):
        raise WeightsError(f'x0 has {len(x0)} entries, expected {len(STATE_NAMES)}')
    try:
        times = tuple(float(settle(i, offset)) for i, offset in enumerate(x0))
    except MiError as error:
        raise WeightsError(f'cannot measure the eq. 1 weights: {error}') from None
    return ConnectionWeights(x0=x0, settling_time=times, source=source, criterion=criterion)
