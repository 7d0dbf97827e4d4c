"""mi_fdm against references it did not write: NASA's NESC check cases and JSBSim (issue 17)."""

import math

import numpy as np
import pytest

from mi_common.errors import MiError
from mi_common.frames import euler_to_quat
from mi_fdm import fdm_check, nesc
from mi_fdm.errors import FdmError, GroundContactError
from mi_fdm.jsbsim_backend import JsbsimLoadError, JsbsimSimulator
from mi_fdm.jsbsim_export import PLANET_FILE, export
from mi_fdm.model import state_derivative
from mi_fdm.simulator import Simulator
from mi_fdm.trim import trim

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


# --- JSBSim flying the exported Drift -------------------------------------------------------

@pytest.fixture(scope='module')
def js():
    return JsbsimSimulator()


def test_exported_drift_loads_and_jsbsim_derivative_is_ours(js):
    assert js.model_name == 'mi_drift'
    rng = np.random.default_rng(17)
    for _ in range(5):
        x = np.zeros(13)
        x[2] = -100.0
        x[3:6] = 21.0, rng.normal(0, 2), rng.normal(0, 3)  # incl. the stall region's edge
        x[6:10] = euler_to_quat(*rng.normal(0, 0.5, 3))
        x[10:13] = rng.normal(0, 1, 3)
        c = np.array([*rng.normal(0, 0.1, 3), rng.uniform(0, 1)])
        ours = state_derivative(x, c)[[3, 4, 5, 10, 11, 12, 2]]
        theirs = js.derivative(x, c)
        # unit conversions of the file (kg, m -> slug, ft) agree to about 1e-5 of g
        np.testing.assert_allclose(theirs, ours, rtol=2e-4, atol=2e-4)


def test_export_writes_aircraft_and_planet(tmp_path):
    path = export(tmp_path)
    assert path == tmp_path / 'aircraft' / 'mi_drift' / 'mi_drift.xml'
    assert (path.parent / PLANET_FILE).is_file()
    assert 'DriftParams' in path.read_text()
    with pytest.raises(MiError, match='exists'):  # refused, not replaced
        export(tmp_path)


def test_trims_agree_with_jsbsim(js):
    rows = fdm_check.compare_trims(js)
    assert [r.case.label for r in rows] == ['level 16 m/s', 'level 22 m/s', 'level 28 m/s',
                                            '45 deg turn 22 m/s']
    assert rows[3].phi[0] == pytest.approx(math.radians(45.0), abs=1e-8)
    for row in rows:
        assert all(row.within()), row


def test_doublets_agree_with_jsbsim_within_2_percent(js):
    rows = fdm_check.compare_doublets(js)
    judged = 0
    for row in rows:
        for signal in fdm_check.SIGNALS:
            value = row.rms_percent(signal)
            if value is not None:
                judged += 1
                assert value <= fdm_check.RMS_TOLERANCE, (row.name, signal, value)
    assert judged == 15  # the elevator doublet moves alpha, q, theta only


# --- the JSBSim backend ---------------------------------------------------------------------

def test_backend_has_the_simulator_interface():
    public = {n for n in dir(Simulator) if not n.startswith('_')}
    assert public <= {n for n in dir(JsbsimSimulator) if not n.startswith('_')}


def test_backend_air_data_is_its_observations(js):
    state, controls = fdm_check.trim_jsbsim(js, 22.0, 0.0, trim(22.0))
    js.reset(state, controls)
    js.step(controls)
    o = js.observe()
    assert js.air_data() == (o.airspeed, o.alpha, o.beta)  # what the stall watch reads


def test_backend_flies_the_trim_steadily(js):
    t = trim(22.0)
    state, controls = fdm_check.trim_jsbsim(js, 22.0, 0.0, t)
    js.reset(state, controls)
    start = js.observe()
    for _ in range(300):  # 3 s
        js.step(controls)
    end = js.observe()
    assert js.step_index == 300 and js.time == pytest.approx(3.0)
    assert js.clamped_count == 0
    np.testing.assert_array_equal(js.controls, controls)
    assert abs(end.alpha - start.alpha) < math.radians(0.001)
    assert abs(end.airspeed - start.airspeed) < 1e-3
    assert abs(end.theta - start.theta) < math.radians(0.005)  # local vertical turns 1e-5 rad
    assert abs(end.position_ned[2] - start.position_ned[2]) < 0.01
    assert end.position_ned[0] == pytest.approx(66.0, abs=0.01)


def test_backend_limits_like_the_simulator_and_stops_at_the_ground(js):
    t = trim(22.0, altitude=3.0)
    js.reset(t.state, t.controls)
    js.step(t.controls + np.array([1.0, 0.0, 0.0, 0.0]))  # far beyond the elevator limit
    assert js.clamped_count == 1
    assert js.controls[0] == pytest.approx(t.controls[0] + 8.7 * 0.01)  # surface rate limit
    dive = t.controls.copy()
    dive[0] = 0.4  # nose down
    with pytest.raises(GroundContactError):
        for _ in range(500):
            js.step(dive)
    last = js.state
    assert -last[2] > 0.0


@pytest.mark.parametrize('text', ['not xml at all', '<?xml version="1.0"?>\n<fdm_config>',
                                  '<?xml version="1.0"?>\n<planet name="x"/>\n'])
def test_backend_refuses_a_file_jsbsim_cannot_load_in_one_line(tmp_path, text):
    bad = tmp_path / 'broken.xml'
    bad.write_text(text)
    with pytest.raises(JsbsimLoadError) as error:
        JsbsimSimulator(aircraft=bad)
    message = str(error.value)
    assert isinstance(error.value, FdmError)
    assert message.startswith(f'{bad}: JSBSim cannot load') and '\n' not in message


def test_backend_names_a_missing_file(tmp_path):
    with pytest.raises(JsbsimLoadError, match='no such JSBSim aircraft file'):
        JsbsimSimulator(aircraft=tmp_path / 'none.xml')
