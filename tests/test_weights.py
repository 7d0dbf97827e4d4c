"""Eq. 1 weights w = t_x0 / x0 from a settling measurement (mi_planner.weights)."""

import math

import numpy as np
import pytest

from mi_controller.errors import ControllerError
from mi_lab.weights import measure_weights
from mi_planner.library import STATE_NAMES
from mi_planner.weights import ConnectionWeights, WeightsError

X0 = (0.1, 0.1, 0.3, 0.2, 0.3, 3.0, 1.0, 0.5, 0.5)
TIMES = (0.2, 1.0, 0.7, 0.9, 4.0, 1.8, 0.05, 0.1, 0.2)


def test_weights_are_settling_time_over_offset_from_the_injected_function():
    calls = []

    def settle(index: int, x0: float) -> float:
        calls.append((index, x0))
        return TIMES[index]

    w = measure_weights(settle, x0=X0, source='test', criterion='hand values')
    assert calls == list(enumerate(X0))
    np.testing.assert_allclose(w.w, np.array(TIMES) / np.array(X0))
    assert w.w[STATE_NAMES.index('u')] == pytest.approx(0.6)  # 1.8 s / 3 m/s
    assert (w.source, w.criterion) == ('test', 'hand values')


def test_weights_round_trip_through_metadata():
    w = measure_weights(lambda i, x0: TIMES[i], x0=X0)
    meta = w.to_meta()
    assert meta['states'] == list(STATE_NAMES)
    np.testing.assert_allclose(meta['w'], w.w)
    assert ConnectionWeights.from_meta(meta) == w


@pytest.mark.parametrize('meta, match', [
    ({'x0': list(X0)}, 'malformed'),
    ({'states': ['a'], 'x0': list(X0), 'settling_time': list(TIMES), 'source': '',
      'criterion': ''}, 'for states'),
    ({'states': list(STATE_NAMES), 'x0': list(X0)[:8], 'settling_time': list(TIMES),
      'source': '', 'criterion': ''}, '8 entries'),
])
def test_malformed_weights_metadata_is_refused(meta, match):
    with pytest.raises(WeightsError, match=match):
        ConnectionWeights.from_meta(meta)


@pytest.mark.parametrize('bad', [-1.0, math.nan, math.inf])
def test_bad_settling_times_are_refused(bad):
    with pytest.raises(WeightsError, match='settling time of phi .* must be finite and >= 0'):
        measure_weights(lambda i, x0: bad if i == 2 else 1.0, x0=X0)


def test_zero_offset_is_refused():
    with pytest.raises(WeightsError, match='nominal offset of alpha'):
        measure_weights(lambda i, x0: 1.0, x0=(0.0,) + X0[1:])


def test_a_run_that_does_not_settle_becomes_a_weights_error():
    def settle(index: int, x0: float) -> float:
        raise ControllerError('psi offset did not settle within 15 s')

    with pytest.raises(WeightsError, match='cannot measure the eq. 1 weights: psi offset'):
        measure_weights(settle, x0=X0)


@pytest.mark.slow
def test_weights_from_the_controller_closed_loop_measurement():
    from mi_controller.settling import NOMINAL_OFFSETS, settling_time

    w = measure_weights()
    assert w.source == 'mi_controller.settling.settling_time'
    np.testing.assert_allclose(w.x0, NOMINAL_OFFSETS)
    times = np.array(w.settling_time)
    assert np.all(np.isfinite(times)) and np.all(times >= 0) and np.all(times < 15.0)
    np.testing.assert_allclose(w.w, times / NOMINAL_OFFSETS)
    phi = STATE_NAMES.index('phi')
    assert w.settling_time[phi] == settling_time(phi, NOMINAL_OFFSETS[phi])
