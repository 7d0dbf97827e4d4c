"""mi_fdm.air (wind, Dryden turbulence, gusts), the flight model in moving air, model mismatch."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad
from scipy.signal import welch

from mi_fdm.air import (
    FOOT,
    KNOT,
    Air,
    AirSettings,
    AirSettingsError,
    DiscreteGust,
    dryden_psd,
    forming_filters,
    low_altitude_intensities,
    low_altitude_scales,
)
from mi_fdm.errors import FdmError
from mi_fdm.model import derivative, derivative_air, params_array
from mi_fdm.params import (
    AERO_FIELDS,
    DRIFT,
    ParamsError,
    params_hash,
    perturbed_params,
)
from mi_fdm.simulator import Simulator, body_to_ned, fly
from mi_fdm.trim import trim

MODERATE = AirSettings(turbulence='moderate', altitude=50.0)
SAMPLE_DT = 0.05  # [s] the long sample's step: 1e6 steps = 13.9 h of flight in ~1 s


def _spec_variances(settings: AirSettings) -> np.ndarray:
    """Variances of [u v w p q r]: the Dryden spectra integrated over [0, inf)."""
    return np.array([quad(lambda w, i=i: dryden_psd(settings, np.array([w]))[i][0], 0.0,
                          np.inf, limit=500)[0] for i in range(6)])


@pytest.fixture(scope='module')
def long_sample() -> np.ndarray:
    return Air.from_seed(MODERATE, SAMPLE_DT, 2024).rows(0, 1_000_000)


@pytest.fixture(scope='module')
def long_sample_psd(long_sample) -> tuple[np.ndarray, np.ndarray]:
    """Welch estimate of [u v w p q r] (4096-sample Hann segments): omega [rad/s], one-sided
    PSD per rad/s."""
    f, psd = welch(long_sample[:, 3:9], fs=1.0 / SAMPLE_DT, nperseg=4096, axis=0)
    return 2.0 * np.pi * f, psd / (2.0 * np.pi)


def test_standard_scales_and_intensities_by_hand():
    # At 1000 ft the low-altitude formulas meet: 0.177 + 0.000823 * 1000 = 1.
    lu, lv, lw = low_altitude_scales(1000 * FOOT)
    assert_allclose([lu, lv, lw], 304.8, rtol=1e-12)
    assert_allclose(low_altitude_intensities(1000 * FOOT, 30 * KNOT), 0.1 * 30 * KNOT,
                    rtol=1e-12)
    # 50 m = 164.04 ft: L_u = 164.04 / 0.3120^1.2 = 663.7 ft; sigma_u / sigma_w = 0.3120^-0.4
    lu, _, lw = low_altitude_scales(50.0)
    assert lu / FOOT == pytest.approx(164.042 / 0.31200 ** 1.2, rel=1e-4)
    assert lw == pytest.approx(50.0)
    su, sv, sw = MODERATE.intensities()
    assert sw == pytest.approx(1.5433, rel=1e-4)  # 0.1 x 30 kt
    assert su == sv == pytest.approx(sw / 0.31200 ** 0.4, rel=1e-4)
    assert AirSettings(turbulence='light').intensities()[2] == pytest.approx(0.1 * 15 * KNOT)
    assert AirSettings(turbulence='severe').intensities()[2] == pytest.approx(0.1 * 45 * KNOT)
    assert AirSettings(length_u=80.0).scale_lengths()[0] == 80.0


@pytest.mark.parametrize('dt', [0.01, SAMPLE_DT])
def test_discretisation_is_exact(dt):
    """The discrete filters keep the continuous stationary covariance, whose outputs have the
    spectra's variances (the standard's sigma_u, sigma_v, sigma_w): exact at any dt."""
    f = forming_filters(MODERATE, dt)
    P, Q = f.stationary, f.noise_root @ f.noise_root.T
    assert_allclose(f.phi @ P @ f.phi.T + Q, P, atol=1e-12 * np.abs(P).max())
    variances = np.diag(f.output @ P @ f.output.T)
    assert_allclose(variances, _spec_variances(MODERATE), rtol=1e-6)
    assert_allclose(np.sqrt(variances[:3]), MODERATE.intensities(), rtol=1e-9)


def test_long_sample_sigmas_within_5_percent(long_sample):
    sigma = long_sample[:, 3:9].std(axis=0)
    assert_allclose(sigma[:3], MODERATE.intensities(), rtol=0.05)
    assert_allclose(sigma[3:], np.sqrt(_spec_variances(MODERATE)[3:]), rtol=0.05)
    assert np.all(long_sample[:, 0:3] == 0.0)


@pytest.mark.parametrize('omega', [1.0, 3.0, 10.0])  # [rad/s]
def test_long_sample_psd_within_10_percent(long_sample_psd, omega):
    """The Welch estimate averaged over +-15 % of omega against the Dryden spectra folded at
    the sample's Nyquist frequency (what sampling a continuous process gives; the fold changes
    u, v, w by < 1.5 % here, p, q, r by up to 15 %)."""
    w, psd = long_sample_psd
    band = (w > omega / 1.15) & (w < omega * 1.15)
    estimate = psd[band].mean(axis=0)
    nyquist = np.pi / SAMPLE_DT
    folded = sum(dryden_psd(MODERATE, np.abs(w[band] + 2.0 * nyquist * k))
                 for k in range(-30, 31))
    assert_allclose(estimate, folded.mean(axis=1), rtol=0.10)


def test_same_seed_same_stream_however_read():
    a = Air.from_seed(MODERATE, 0.01, 7).rows(0, 10_000)
    other = Air.from_seed(MODERATE, 0.01, 7)
    pieces = np.vstack([other.rows(0, 3), other.rows(3, 5000), other.rows(5003, 4997)])
    assert np.array_equal(a, pieces)
    assert np.array_equal(np.array([other.sample(k) for k in range(9990, 10_000)]), a[9990:])
    assert np.array_equal(other.rows(0, 10), a[:10])  # re-read from the start (rewind)
    assert np.array_equal(Air(MODERATE, 0.01, np.random.default_rng(7)).rows(0, 10_000), a)
    assert not np.array_equal(Air.from_seed(MODERATE, 0.01, 8).rows(0, 10), a[:10])


def test_same_seed_same_flight_and_reset_replays():
    t = trim(22.0, altitude=50.0)
    settings = AirSettings(turbulence='light', wind_ned=(0.0, 3.0, 0.0), altitude=50.0)
    runs = []
    for sim in (Simulator(air=Air.from_seed(settings, 0.01, 5)),) * 2 + (
            Simulator(air=Air.from_seed(settings, 0.01, 5)),):
        sim.reset(t.state, t.controls)
        for _ in range(700):
            sim.step(t.controls)
        runs.append(sim.state)
    assert np.array_equal(runs[0], runs[1]) and np.array_equal(runs[0], runs[2])
    assert not np.array_equal(runs[0], t.state)


@pytest.mark.parametrize('kwargs, words', [
    ({'turbulence': 'strong'}, "turbulence 'strong' is not one of none, light, moderate"),
    ({'length_u': -5.0}, 'length_u must be >= 0 m'),
    ({'length_w': -1.0}, 'length_w must be >= 0 m'),
    ({'turbulence': 'light', 'altitude': 500.0}, 'outside the low-altitude turbulence model'),
    ({'airspeed': 0.0}, 'airspeed must be > 0'),
])
def test_bad_settings_are_one_line_errors(kwargs, words):
    with pytest.raises(AirSettingsError) as error:
        AirSettings(**kwargs)
    assert words in str(error.value) and '\n' not in str(error.value)
    assert isinstance(error.value, FdmError)


def test_bad_gust_is_a_one_line_error():
    with pytest.raises(AirSettingsError, match='gust length must be > 0 m') as error:
        DiscreteGust(start=1.0, length=-3.0, amplitude=(0.0, 0.0, 1.0))
    assert '\n' not in str(error.value)


def test_one_minus_cosine_gust_by_hand():
    gust = DiscreteGust(start=1.0, length=22.0, amplitude=(0.0, 0.0, 2.0), hold=11.0)
    rows = Air.from_seed(AirSettings(gusts=(gust,), airspeed=22.0), 0.01, 0).rows(0, 400)
    w = rows[:, 5]  # at V = 22 m/s: rise over 1 s, hold 0.5 s, fall over 1 s
    assert w[100] == 0.0 and w[350] == 0.0 and np.all(rows[:, [3, 4, 6, 7, 8]] == 0.0)
    assert w[150] == pytest.approx(1.0)  # half way up: v_m / 2 (1 - cos(pi / 2))
    assert w[175] == pytest.approx(1.0 + math.sqrt(0.5))  # 3/4 up
    assert_allclose(w[200:251], 2.0)
    assert w[300] == pytest.approx(1.0)
    stay = DiscreteGust(start=0.0, length=22.0, amplitude=(1.0, 0.0, 0.0), hold=math.inf)
    assert_allclose(Air.from_seed(AirSettings(gusts=(stay,)), 0.01, 0).rows(0, 5000)[100:, 3],
                    1.0)


@pytest.mark.parametrize('turn_rate', [0.0, 0.3])
def test_steady_wind_displaces_the_ground_path_by_wind_times_time(turn_rate):
    """A trim flown in the air mass: same air-relative motion, the ground path shifted by
    wind x t (horizontal wind: the altitude, hence the density, stays that of still air)."""
    t = trim(22.0, turn_rate=turn_rate)
    wind = np.array([3.0, -4.0, 0.0])
    commands = np.tile(t.controls, (2000, 1))
    still = fly(t.state, t.controls, commands)
    start = t.state.copy()
    start[3:6] += body_to_ned(start).T @ wind  # ground velocity = air-relative + wind
    windy = fly(start, t.controls, commands,
                air=Air.from_seed(AirSettings(wind_ned=tuple(wind)), 0.01, 0))
    time = np.arange(len(still.states)) * 0.01
    assert len(windy.states) == 2001
    assert_allclose(windy.states[:, 0:3], still.states[:, 0:3] + time[:, None] * wind,
                    atol=1e-8)
    assert_allclose(windy.states[:, 6:13], still.states[:, 6:13], atol=1e-6)


def test_observation_reports_airspeed_and_ground_velocity_apart():
    t = trim(22.0)
    wind = np.array([0.0, 6.0, 0.0])  # 6 m/s from the west
    sim = Simulator(air=Air.from_seed(AirSettings(wind_ned=tuple(wind)), 0.01, 0))
    start = t.state.copy()
    start[3:6] += body_to_ned(start).T @ wind
    sim.reset(start, t.controls)
    for _ in range(100):
        sim.step(t.controls)
    o = sim.observe()
    assert o.airspeed == pytest.approx(22.0, abs=1e-9)
    assert o.alpha == pytest.approx(t.alpha, abs=1e-9) and o.beta == pytest.approx(0.0, abs=1e-9)
    assert_allclose(o.wind_ned, wind)
    assert_allclose(o.air_velocity_ned, [22.0 * math.cos(t.gamma), 0.0, 0.0], atol=1e-6)
    assert o.ground_speed == pytest.approx(math.hypot(22.0, 6.0), abs=1e-6)
    assert o.eq1_state[5] == pytest.approx(t.state[3], abs=1e-9)  # u relative to the air
    assert sim.air_data() == (o.airspeed, o.alpha, o.beta)  # the observation's, to the bit


def test_still_and_calm_air_are_bit_identical():
    """No air, a calm Air, and the air kernel in a zero row: the same numbers to the bit."""
    t = trim(22.0, turn_rate=0.2, altitude=300.0)
    rng = np.random.default_rng(3)
    commands = t.controls + 0.02 * np.sin(np.arange(3000)[:, None] * rng.uniform(0.001, 0.02, 4))
    reference = fly(t.state, t.controls, commands)
    assert len(reference.states) == 3001
    calm = fly(t.state, t.controls, commands, air=Air.from_seed(AirSettings(), 0.01, 0))
    assert np.array_equal(reference.states, calm.states)
    a, b = Simulator(), Simulator(air=Air.from_seed(AirSettings(), 0.01, 0))
    for sim in (a, b):
        sim.reset(t.state, t.controls)
        for k in range(1000):
            sim.step(commands[k])
    assert np.array_equal(a.state, b.state) and np.array_equal(a.state, reference.states[1000])
    P = params_array()
    still, zero_air = np.empty(13), np.empty(13)
    for x in reference.states[::97]:
        derivative(x, t.controls, P, still)
        derivative_air(x, t.controls, P, np.zeros(9), zero_air)
        assert np.array_equal(still, zero_air)


def test_gust_rates_enter_the_damping_terms():
    t = trim(22.0)
    P = params_array()
    base, gusty = np.empty(13), np.empty(13)
    derivative(t.state, t.controls, P, base)
    derivative_air(t.state, t.controls, P, np.array([0, 0, 0, 0, 0, 0, 0.5, 0, 0.0]), gusty)
    # a roll gust p_g acts as a roll rate of -p_g: Cl_p < 0 damping rolls the aircraft with it
    assert gusty[10] - base[10] > 0.0
    assert_allclose(gusty[:10], base[:10], atol=1e-12)


def test_perturbed_params_bounds_seed_and_hash():
    a = perturbed_params(DRIFT, np.random.default_rng(11))
    assert a == perturbed_params(DRIFT, np.random.default_rng(11))
    assert a != perturbed_params(DRIFT, np.random.default_rng(12))
    assert params_hash(a) != params_hash(DRIFT)
    for name in AERO_FIELDS:
        nominal, value = getattr(DRIFT, name), getattr(a, name)
        assert (value == 0.0) if nominal == 0.0 else 0.85 <= value / nominal <= 1.15
    assert 0.9 <= a.mass / DRIFT.mass <= 1.1
    for name in ('Ixx', 'Iyy', 'Izz', 'Ixz'):
        assert 0.9 <= getattr(a, name) / getattr(DRIFT, name) <= 1.1
    thrust = a.thrust_to_weight * a.mass / (DRIFT.thrust_to_weight * DRIFT.mass)
    assert 0.9 <= thrust <= 1.1
    assert a.wing_span == DRIFT.wing_span and a.elevator_limit == DRIFT.elevator_limit
    assert perturbed_params(DRIFT, np.random.default_rng(0), 0, 0, 0, 0) == DRIFT
    with pytest.raises(ParamsError, match='aero perturbation must be in'):
        perturbed_params(DRIFT, np.random.default_rng(0), aero=-0.1)
    trim(22.0, params=a)  # still a flyable aircraft


def test_library_refuses_the_perturbed_model():
    from mi_planner.errors import LibraryError
    from mi_planner.library import DEFAULT_LIBRARY, load_library

    with pytest.raises(LibraryError, match='built for other FDM parameters'):
        load_library(DEFAULT_LIBRARY, fdm_hash=params_hash(
            perturbed_params(DRIFT, np.random.default_rng(1))))


def test_restore_continues_the_air_stream_bit_for_bit():
    """A checkpoint restore at step k (mi_fdm.checkpoint) picks the stream up at row k (here
    across a block boundary of the stream)."""
    t = trim(22.0, altitude=300.0)
    settings = AirSettings(turbulence='light', wind_ned=(2.0, 0.0, 0.0), altitude=50.0)
    first = Simulator(air=Air.from_seed(settings, 0.01, 9))
    first.reset(t.state, t.controls)
    for k in range(4200):
        if k == 4000:
            state, controls = first.state, first.controls
        first.step(t.controls)
    second = Simulator(air=Air.from_seed(settings, 0.01, 9))
    second.restore(state, controls, 4000)
    for _ in range(200):
        second.step(t.controls)
    assert np.array_equal(first.state, second.state)
    assert np.array_equal(first.air_row(), second.air_row())
