"""The CasADi twin (mi_fdm.symbolic_model) against the numeric model (mi_fdm.model), still air."""

import math

import numpy as np
import pytest

from mi_common.frames import euler_to_quat
from mi_fdm.atmosphere import STANDARD_GRAVITY, gravity
from mi_fdm.model import forces_and_moments, stall_angle, state_derivative
from mi_fdm.params import DRIFT, DriftParams
from mi_fdm.symbolic_model import SymbolicDrift
from mi_fdm.trim import trim


def _random_state(rng: np.random.Generator, alpha: float) -> np.ndarray:
    x = np.zeros(13)
    x[0:2] = rng.uniform(-500, 500, 2)
    x[2] = -rng.uniform(1.0, 3000.0)
    speed = rng.uniform(3.0, 45.0)
    beta = rng.uniform(-0.6, 0.6)
    x[3:6] = speed * np.array([math.cos(alpha) * math.cos(beta), math.sin(beta),
                               math.sin(alpha) * math.cos(beta)])
    x[6:10] = euler_to_quat(rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 1.5),
                            rng.uniform(-math.pi, math.pi))
    x[10:13] = rng.uniform(-8.0, 8.0, 3)
    return x


def _random_controls(rng: np.random.Generator) -> np.ndarray:
    return np.array([*rng.uniform(-0.5, 0.5, 3), rng.uniform(0.0, 1.0)])


def _alphas(rng: np.random.Generator) -> np.ndarray:
    """Attached flow, both sides of the stall (critical angle +-2 deg) and deep stall."""
    crit = stall_angle()
    return np.concatenate([rng.uniform(-0.2, 0.2, 60), crit + rng.uniform(-0.035, 0.035, 60),
                           -crit + rng.uniform(-0.035, 0.035, 30), rng.uniform(-3.1, 3.1, 50)])


@pytest.mark.parametrize('params', [DRIFT, DriftParams(mass=0.31, Cm_alpha=-0.5, CD0=0.02,
                                                       stall_alpha0=0.25, Ixz=0.001)])
def test_derivative_matches_the_numeric_model(params: DriftParams) -> None:
    f, _ = SymbolicDrift(params).functions()
    rng = np.random.default_rng(13)
    for alpha in _alphas(rng):
        x, c = _random_state(rng, alpha), _random_controls(rng)
        numeric = state_derivative(x, c, params)
        symbolic = np.asarray(f(x, c)).ravel()
        np.testing.assert_allclose(symbolic, numeric, rtol=1e-9,
                                   atol=1e-9 * (1.0 + np.max(np.abs(numeric))))


def test_load_factor_is_the_aerodynamic_normal_force() -> None:
    _, n = SymbolicDrift().functions()
    rng = np.random.default_rng(5)
    for alpha in _alphas(rng)[:40]:
        x, c = _random_state(rng, alpha), _random_controls(rng)
        force, _ = forces_and_moments(x, c)
        e0, e1, e2, e3 = x[6:10]
        gravity_z = DRIFT.mass * gravity(-x[2]) * (e3 * e3 + e0 * e0 - e1 * e1 - e2 * e2)
        expected = -(force[2] - gravity_z) / (DRIFT.mass * STANDARD_GRAVITY)
        assert float(n(x, c)) == pytest.approx(expected, rel=1e-9, abs=1e-9)


def test_load_factor_of_a_60_deg_banked_turn_is_two() -> None:
    _, n = SymbolicDrift().functions()
    level = trim(22.0, altitude=0.0)
    turn = trim(22.0, turn_rate=STANDARD_GRAVITY * math.tan(math.radians(60)) / 22.0,
                altitude=0.0)
    # level: the body z axis is pitched by theta out of the vertical, so n = cos(theta) exactly
    assert float(n(level.state, level.controls)) == pytest.approx(math.cos(level.theta),
                                                                  abs=1e-9)
    # coordinated turn: 1 / cos(phi) = 2, less the small share of the lift that alpha tilts
    # forward (alpha < 2 deg here)
    assert float(n(turn.state, turn.controls)) == pytest.approx(2.0, rel=2e-3)
