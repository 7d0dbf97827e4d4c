"""Eq. 1 weights w = t_x0 / x0 from a settling measurement (mi_planner.weights)."""

import math
from pathlib import Path

import numpy as np
import pytest

from mi_controller.errors import ControllerError
from mi_lab.weights import measure_weights
from mi_planner.library import STATE_NAMES
from mi_planner.weights import ConnectionWeights, WeightsError

X0 = (0.1, 0.1, 0.3, 0.2, 0.3, 3.0, 1.0, 0.5, 0.5)
TIMES = (0.2, 1.0, 0.7, 0.9, 4.0, 1.8, 0.05, 0.1, 0.2)

# Today's eq. 1 settling times t_x0 [s] of the real controller (alpha, beta, phi, theta, psi, u,
# p, q, r), from NOMINAL_OFFSETS (5, 5, 20, 10, 20 deg, 3 m/s, 60, 30, 30 deg/s): printed on
# 2026-12-17 by `mi_lab.weights.measure_weights()` (39 s live, so only the slow test repeats
# it), identical to the weights stored in the metadata of the committed connections_pruned.npz
# and of the connections.npz that make setup builds (primitive library 7c108c49b80eac8f).
PINNED_SETTLING_TIME = (0.22, 1.18, 0.68, 0.94, 4.18, 1.82, 0.02, 0.04, 0.17)
PINNED_WEIGHTS = (2.521014, 13.521804, 1.948057, 5.385803, 11.974818, 0.606667, 0.019099,
                  0.076394, 0.324676)
# 5 % of today's value, and at least one step of the settling run (0.01 s): t_x0 is the time
# of a closed-loop sample, so the smallest ones (p: 0.02 s) move in steps of 50 %.
PIN_RTOL, PIN_ATOL_S = 0.05, 0.01
DATA = Path(__file__).resolve().parents[1] / 'src/mi_planner/mi_planner/data'


def assert_pinned(weights: ConnectionWeights) -> None:
    """Settling times within the pin, the weights consistent with them and the nominal x0."""
    from mi_controller.settling import NOMINAL_OFFSETS

    np.testing.assert_allclose(weights.x0, NOMINAL_OFFSETS, rtol=1e-12)
    np.testing.assert_allclose(weights.settling_time, PINNED_SETTLING_TIME, rtol=PIN_RTOL,
                               atol=PIN_ATOL_S)
    np.testing.assert_allclose(weights.w, np.array(weights.settling_time) / NOMINAL_OFFSETS)
    pinned = np.array(PINNED_WEIGHTS)
    slack = PIN_RTOL * pinned + PIN_ATOL_S / NOMINAL_OFFSETS
    assert np.all(np.abs(weights.w - pinned) <= slack), (weights.w, pinned)


def test_pinned_weights_are_today_s_settling_times_over_the_nominal_offsets():
    from mi_controller.settling import NOMINAL_OFFSETS

    np.testing.assert_allclose(np.array(PINNED_SETTLING_TIME) / NOMINAL_OFFSETS,
                               PINNED_WEIGHTS, atol=1e-6)


@pytest.mark.parametrize('name', ['connections_pruned.npz', 'connections.npz'])
def test_connection_libraries_carry_the_pinned_weights(name):
    from mi_planner.connections import load_connections

    path = DATA / name
    if name == 'connections.npz' and not path.exists():
        pytest.skip('connections.npz is derived: built by make setup')  # the pruned one is not
    weights = load_connections(path).weights
    assert weights is not None
    assert weights.source == 'mi_controller.settling.settling_time'
    assert '0.1 x0_i' in weights.criterion and '22 m/s level trim' in weights.criterion
    assert_pinned(weights)


def test_live_psi_settling_time_is_pinned():
    """One state measured live on today's controller and FDM (a few seconds): psi, the
    longest settling time and the second largest weight."""
    from mi_controller.settling import NOMINAL_OFFSETS, settling_time

    psi = STATE_NAMES.index('psi')
    measured = settling_time(psi, NOMINAL_OFFSETS[psi])
    assert measured == pytest.approx(PINNED_SETTLING_TIME[psi], rel=PIN_RTOL, abs=PIN_ATOL_S)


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
    assert_pinned(w)
