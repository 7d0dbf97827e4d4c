"""The Sec. IV.D / IV.E experiments (mi_lab.experiments, `mi experiment ...`)."""

import csv
import itertools

import numpy as np
import pytest

from mi_bringup.cli import main
from mi_lab.experiments import (
    FieldResult,
    fighter_connection,
    fighter_connections,
    fighter_plan,
    fly_reference,
    shared_prefix,
    summarize,
)
from mi_planner.connections import load_connections
from mi_planner.library import DEFAULT_CONNECTIONS, DEFAULT_LIBRARY, KIND_FIGHTER, load_library
from mi_planner.plan import junction_gaps


@pytest.fixture(scope='module')
def library():
    return load_library(DEFAULT_LIBRARY)


@pytest.fixture(scope='module')
def weights(library):
    if not DEFAULT_CONNECTIONS.is_file():
        pytest.skip(f'{DEFAULT_CONNECTIONS} missing: run `make setup`')
    return load_connections(DEFAULT_CONNECTIONS, library.library_id).weights


@pytest.fixture(scope='module')
def bfm(library, weights):
    return fighter_connections(library, weights)


def result(seed, interruption, success, distance, error):
    return FieldResult(seed=seed, interruption=interruption, success=success,
                       reason='goal' if success else 'collision', distance=distance,
                       path_length=distance, flight_time=distance / 22.0, interruptions=1,
                       replans=0, failed_decisions=0, mean_position_error=error,
                       max_position_error=2 * error, fdm_failure=False)


def test_summary_numbers_by_hand():
    results = [result(0, True, True, 750.0, 1.0), result(1, True, False, 300.0, 3.0),
               result(2, True, True, 750.0, 2.0), result(3, True, False, 450.0, 6.0),
               result(0, False, False, 100.0, 0.5)]
    s = summarize(results, True)
    assert s.fields == 4 and s.success_rate == 50.0
    assert s.mean_distance == pytest.approx((750 + 300 + 750 + 450) / 4)
    assert s.mean_distance_failed == pytest.approx(375.0)
    assert s.mean_position_error == pytest.approx(3.0) and s.max_position_error == 12.0
    assert summarize(results, False).success_rate == 0.0


def test_fighter_connections_match_a_brute_force_eq1(library, weights, bfm):
    fighters = [m for m in library.maneuvers if m.kind == KIND_FIGHTER]
    w = weights.w.copy()
    w[4] = 0.0  # psi is a symmetry variable (ConnectionSettings.literal False)
    expected = {}
    for ma, mb in itertools.permutations(fighters, 2):
        d = (ma.state[:, None, :] - mb.state[None, :, :]) * w
        t = np.sqrt((d * d).sum(axis=2))
        for i, j in zip(*np.nonzero(t < 2.5), strict=True):
            expected[(ma.id, int(i), mb.id, int(j))] = t[i, j]
    found = {(int(a), int(i), int(b), int(j)): float(t) for a, i, b, j, t in zip(
        bfm.from_maneuver, bfm.from_sample, bfm.to_maneuver, bfm.to_sample, bfm.t_ab,
        strict=True)}
    assert found.keys() == expected.keys()
    for key, t in expected.items():
        assert found[key] == pytest.approx(t, rel=1e-6, abs=1e-6)


def test_connection_rule_picks_the_smallest_t_ab_in_the_middle_third(library, bfm):
    ids = {m.name: m.id for m in library.maneuvers}
    for first, second in (('loop', 'immelmann'), ('barrel_roll', 'loop')):
        a, b = ids[first], ids[second]
        n = library.maneuvers[a].samples
        candidates = sorted(
            (float(t), int(i), int(j)) for fa, i, fb, j, t in zip(
                bfm.from_maneuver, bfm.from_sample, bfm.to_maneuver, bfm.to_sample, bfm.t_ab,
                strict=True)
            if fa == a and fb == b and n // 3 <= i < 2 * n // 3
            and not shared_prefix(library, a, int(i), b, int(j)))
        chosen = fighter_connection(library, bfm, a, b)
        assert (chosen.t_ab, chosen.i, chosen.j) == pytest.approx(candidates[0])
        assert n // 3 <= chosen.i < 2 * n // 3


def test_interrupted_bfm_is_continuous_and_flown_closely(library, bfm):
    ids = {m.name: m.id for m in library.maneuvers}
    connection = fighter_connection(library, bfm, ids['barrel_roll'], ids['loop'])
    plan = fighter_plan(library, ids['barrel_roll'], connection=connection)
    jumps, turns, gaps = junction_gaps(plan, library)
    np.testing.assert_allclose(jumps, 0.0, atol=1e-3)  # float32 splices
    np.testing.assert_allclose(turns, 0.0, atol=1e-5)
    np.testing.assert_allclose(gaps, 0.0, atol=1e-9)
    flight = fly_reference(plan, library)
    assert flight.failure is None
    assert flight.time[-1] == pytest.approx(plan.duration)
    # the 1.35 s state jump costs a few metres, inside the 10 m bumper
    assert flight.position_error.max() < 5.0


def test_fields_command_is_independent_of_the_worker_count(tmp_path, weights):
    tables = []
    for workers in (1, 2):
        out = tmp_path / f'w{workers}'
        assert main(['experiment', 'fields', '--fields', '1', '--seed-base', '3',
                     '--workers', str(workers), '--plots', '1', '--out', str(out)]) == 0
        with open(out / 'fields.csv') as stream:
            tables.append(list(csv.DictReader(stream)))
        summary = (out / 'summary.md').read_text()
        assert '| success rate | 100.0 % | 53.8 % |' in summary  # seed 3 is crossed
        assert (out / 'field_3.png').stat().st_size > 10_000
    assert tables[0] == tables[1]
    assert [row['interruption'] for row in tables[0]] == ['True', 'False']
