"""mi_fdm.linearize: Jacobians against the simulator, the issue 3 targets, the paper's eq. 3-4."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from mi_bringup.cli import main as mi_main
from mi_fdm import paper_model
from mi_fdm.linearize import (
    LAT_INPUTS,
    LAT_STATES,
    LON_INPUTS,
    LON_STATES,
    check_dominant_derivatives,
    euler_state,
    linearize,
    modes,
    quaternion_state,
)
from mi_fdm.simulator import fly
from mi_fdm.trim import trim


@pytest.fixture(scope='module')
def cruise():
    t = trim(22.0)
    return t, linearize(t)


def test_jacobians_agree_with_short_simulations_of_the_nonlinear_model(cruise):
    # Independent reference: perturb the trim, fly one tiny RK4 step of the quaternion model in
    # the simulator and take the rate of change of the Euler state, (x(h) - x(0)) / h ~ f(x(0)).
    t, model = cruise
    x_trim = euler_state(t.state)
    h, d = 1e-6, 1e-5

    def rate(x12, controls):
        flight = fly(quaternion_state(x12), controls, controls[None, :], dt=h)
        return (euler_state(flight.states[1]) - x12) / h

    base = rate(x_trim, t.controls)
    assert_allclose(base[3:], 0.0, atol=1e-6)  # a trim: only the position moves
    for i in range(12):
        x = x_trim.copy()
        x[i] += d
        column = (rate(x, t.controls) - base) / d
        assert_allclose(column[3:], model.A[3:, i], rtol=2e-3, atol=2e-3, err_msg=f'A col {i}')
    for j in range(4):
        c = t.controls.copy()
        c[j] += d
        column = (rate(x_trim, c) - base) / d
        assert_allclose(column[3:], model.B[3:, j], rtol=2e-3, atol=2e-3, err_msg=f'B col {j}')


def test_subsystems_are_the_paper_variables_of_the_full_jacobian(cruise):
    _, model = cruise
    assert_allclose(model.A_lon, model.A[np.ix_(LON_STATES, LON_STATES)])
    assert_allclose(model.B_lat, model.B[np.ix_(LAT_STATES, LAT_INPUTS)])
    assert_allclose(model.B_lon[:, 1], model.B[LON_STATES, LON_INPUTS[1]])
    # Kinematic entries: gravity g cos(theta) and the Euler-rate rows.
    theta = cruise[0].theta
    assert model.A_lon[0, 3] == pytest.approx(-9.806 * math.cos(theta), rel=1e-3)
    assert model.A_lat[0, 3] == pytest.approx(9.806 * math.cos(theta), rel=1e-3)
    assert_allclose(model.A_lon[3], [0.0, 0.0, 1.0, 0.0], atol=1e-6)
    assert model.A_lat[3, 1] == pytest.approx(1.0, abs=1e-6)
    assert model.A_lon[1, 2] == pytest.approx(22.0, rel=0.1)  # Z_q ~ u*


def test_dominant_derivatives_within_30_percent_of_the_paper_with_physical_signs(cruise):
    checks = check_dominant_derivatives(cruise[1])
    assert [c.name for c in checks] == ['Z_w', 'M_w', 'M_q', 'Y_v', 'L_p', 'N_r', 'M_de',
                                        'L_da', 'N_dr']
    for check in checks:
        assert check.sign_ok, check
        assert 0.7 <= check.ratio <= 1.3, check
        assert check.passed


def test_short_period_roll_and_dutch_roll_are_stable(cruise):
    _, model = cruise
    m = modes(model.A_lon, model.A_lat)
    assert np.all(m.short_period.real < -5.0)
    assert m.roll.real < -20.0
    assert np.all(m.dutch_roll.real < 0.0) and abs(m.dutch_roll[0].imag) > 1.0
    # Slow modes: reported, stable at this trim too.
    assert np.all(m.phugoid.real < 0.0) and m.spiral.real < 0.0


@pytest.mark.parametrize('airspeed', [16.0, 28.0])
def test_fast_modes_stay_stable_across_level_speeds(airspeed):
    model = linearize(trim(airspeed))
    m = modes(model.A_lon, model.A_lat)
    assert np.all(m.short_period.real < 0) and m.roll.real < 0
    assert np.all(m.dutch_roll.real < 0)


def test_paper_matrices_have_the_printed_unstable_roots_near_58():
    lon = np.linalg.eigvals(paper_model.A_LON)
    lat = np.linalg.eigvals(paper_model.A_LAT)
    assert 57.0 < lon.real.max() < 59.0
    assert 56.0 < lat.real.max() < 58.0
    assert paper_model.A_LON[1, 1] == 53.35 and paper_model.A_LAT[1, 1] == 55.47
    assert paper_model.B_LAT[1, 0] == 1135 and paper_model.B_LON[2, 0] == 210.1


def test_cli_linearize_prints_both_models_and_nine_passes(capsys):
    assert mi_main(['fdm', 'linearize', '--airspeed', '22']) == 0
    out = capsys.readouterr().out
    assert out.count('PASS') == 9 and 'FAIL' not in out
    assert 'paper A_lon' in out and 'ratio ours/paper' in out and '58.016' in out
