"""The FDM node's air and model-mismatch parameters without a graph (mi_fdm.fdm_node): wind in
ENU, the harness's turbulence stream for a seed, the perturbed Drift, one-line errors."""

import numpy as np
import pytest

from mi_fdm.air import Air, AirSettings
from mi_fdm.errors import FdmError
from mi_fdm.fdm_node import (
    FdmNodeSettings,
    air_settings,
    flight_identity,
    flown_params,
    make_simulator,
    session_settings,
    validate,
)
from mi_fdm.params import DRIFT, params_hash, perturbed_params
from mi_fdm.session import FlightSession
from mi_fdm.simulator import Simulator


def fly(settings: FdmNodeSettings, steps: int = 300) -> FlightSession:
    session = FlightSession(session_settings(settings), make_simulator(settings))
    for _ in range(steps):
        session.step()
    return session


def test_an_east_wind_carries_the_aircraft_east_at_its_airspeed():
    still = fly(FdmNodeSettings())
    windy = fly(FdmNodeSettings(wind=(3.0, 0.0, 0.0)))  # ENU: towards the east
    o = windy.sim.observe()
    assert o.airspeed == pytest.approx(22.0, abs=0.3)  # the trim relative to the air holds
    assert o.velocity_ned[1] == pytest.approx(3.0, abs=0.3)  # ground velocity, NED east
    assert windy.sim.state[1] - still.sim.state[1] == pytest.approx(9.0, abs=1.0)  # 3 s


def test_the_node_flies_the_harness_turbulence_stream_of_its_seed():
    settings = FdmNodeSettings(turbulence='moderate', air_seed=7)
    node = fly(settings, 200)
    air = Air.from_seed(AirSettings(turbulence='moderate'), 0.01, 7)  # as mi_lab's fly_fdm
    harness = FlightSession(session_settings(settings),
                            lambda dt: Simulator(dt=dt, air=air))
    for _ in range(200):
        harness.step()
    assert np.array_equal(node.sim.state, harness.sim.state)
    assert not np.array_equal(node.sim.state, fly(FdmNodeSettings(), 200).sim.state)


def test_a_mismatch_seed_flies_other_parameters_and_the_checkpoint_knows():
    settings = FdmNodeSettings(mismatch_seed=3)
    assert flown_params(FdmNodeSettings()) is DRIFT
    flown = flown_params(settings)
    assert flown == perturbed_params(DRIFT, np.random.default_rng(3))
    assert params_hash(flown) != params_hash(DRIFT)
    session = fly(settings, 1)
    assert session.sim.params == flown
    identity = flight_identity(settings, session.sim.params)
    assert identity['fdm_hash'] == params_hash(flown) and identity['mismatch_seed'] == 3
    assert identity['wind'] == [0.0, 0.0, 0.0]


@pytest.mark.parametrize('bad, match', [
    ({'turbulence': 'stormy'}, 'stormy'),
    ({'wind': (1.0, 2.0)}, 'wind'),
    ({'backend': 'jsbsim', 'wind': (3.0, 0.0, 0.0)}, 'still air only'),
])
def test_bad_air_parameters_are_one_line_errors(bad, match):
    settings = FdmNodeSettings(**bad)
    with pytest.raises(FdmError, match=match) as error:
        validate(settings)
        make_simulator(settings)
    assert '\n' not in str(error.value)
    assert air_settings(FdmNodeSettings()).calm
