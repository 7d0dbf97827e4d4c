"""Measuring the eq. 1 weights by closed-loop settling (paper Sec. III.A); mi_planner.weights
holds what is measured (ConnectionWeights) and how connection files store it."""

from collections.abc import Callable
from dataclasses import dataclass

from mi_common.errors import MiError
from mi_planner.library import STATE_NAMES
from mi_planner.weights import ConnectionWeights, WeightsError

# settle(state_index, x0) -> settling time [s] of the closed loop after eq. 1 state
# `state_index` (order of STATE_NAMES) is offset by x0 (rad, m/s or rad/s).
SettlingFunction = Callable[[int, float], float]


@dataclass(frozen=True)
class WeightSettings:
    """The settling run: level trim airspeed [m/s], band as a fraction of x0, run length [s]."""

    airspeed: float = 22.0
    band_fraction: float = 0.1
    horizon: float = 20.0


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
