"""The weights of eq. 1, w = t_x0 / x0, as connection files store them (paper Sec. III.A).

For each of the nine non-invariant states x = [alpha beta phi theta psi u p q r], t_x0 is the
time [s] the closed loop (the mi_controller tracker on the mi_fdm Drift model) takes to settle
back to the level trim after that one state is offset by its nominal x0; w = t_x0 / x0 [s per
rad, s per m/s, s per rad/s], so w * (x_a - x_b) is roughly the time to recover from a state
jump of x_a - x_b.

The measurement (mi_lab.weights) is `mi_controller.settling.settling_time`, and x0 its
`NOMINAL_OFFSETS` (alpha, beta 5 deg; phi 20 deg; theta 10 deg; psi 20 deg; u 3 m/s; p 60 deg/s;
q, r 30 deg/s). Settling criterion (`mi_lab.weights.WeightSettings`): the last time any of the
nine state errors lies outside band_fraction * x0_i (default 10 %) in a `horizon` (20 s) run
from the level trim at `airspeed` (22 m/s), pure eq. 2 state feedback.
Tests inject other settling functions.

The weights are stored in the connection library file's metadata (`weights`: x0, settling times,
w, source, criterion), so every connection file says which weights produced its t_ab.
"""

import math
from dataclasses import dataclass

import numpy as np

from mi_planner.errors import LibraryError
from mi_planner.library import STATE_NAMES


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
