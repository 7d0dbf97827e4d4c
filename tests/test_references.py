"""mi_fdm against references it did not write: NASA's NESC check cases and JSBSim (issue 17)."""

import math

import numpy as np
import pytest

from mi_fdm import nesc

# --- NASA NESC check cases (NASA/TM-2015-218675) --------------------------------------------


@pytest.fixture(scope='module', params=(1, 2, 3))
def nesc_case(request):
    return nesc.check_case(request.param)


def test_nesc_case_within_the_flat_earth_tolerance(nesc_case):
    failed = [c for c in nesc_case.checks if not c.passed]
    assert not failed, '; '.join(
        f'case {c.case} {c.signal}: |error| {c.error:.4g} > {c.tolerance:.4g} at {c.worst_time} s'
        for c in failed)


def test_nesc_extracts_hold_every_tool_for_30_s():
    for number, tools in ((1, 6), (2, 5), (3, 5)):
        reference = nesc.load_reference(number)
        assert len(reference.tools) == tools
        assert reference.times[0] == 0.0 and reference.times[-1] == 30.0
        assert len(reference.times) == 61


def test_sphere_shows_the_earth_rate_alone_and_our_gravity_explains_the_altitude():
    result = nesc.check_case(1)
    # The tools' NED frame turns about north with the Earth: their roll angle of a body that
    # does not rotate in inertial space is -omega_e t; ours stays 0.
    assert result.mean['phi_deg'][-1] == pytest.approx(-math.degrees(nesc.EARTH_RATE * 30.0),
                                                       rel=1e-3)
    assert np.all(result.ours['phi_deg'] == 0.0)
    # Ours falls further by the gravity difference alone (0.5 dg t^2, dg about 0.026 m/s^2).
    dg = nesc.gravity_difference(np.array([9144.0, 4755.0]))
    assert np.all((dg > 0.025) & (dg < 0.0275))
    drop = result.mean['altitude_m'][-1] - result.ours['altitude_m'][-1]
    assert drop == pytest.approx(0.5 * float(np.mean(dg)) * 30.0 ** 2, rel=0.01)


def test_undamped_brick_matches_the_agreeing_tools_to_the_earth_rate():
    result = nesc.check_case(2)
    ours = result.ours
    for i, tool in enumerate(result.reference.tools):
        if tool == '02':  # its roll angle drifts 3.7 deg from the others' by 30 s
            continue
        rates = [result.reference.values[s][i] - ours[s] for s in nesc.RATES]
        # [deg/s] within the Earth rate (0.0042 deg/s) and the printed digits
        assert np.max(np.abs(rates)) < math.degrees(nesc.EARTH_RATE) + nesc.FLOOR
        phi = nesc._wrap(result.reference.values['phi_deg'][i] - ours['phi_deg'])
        assert phi[-1] == pytest.approx(-math.degrees(nesc.EARTH_RATE * 30.0), abs=0.002)
