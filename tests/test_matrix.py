"""mi_lab.matrix: the robustness matrix's pieces without flying it (issue 14 points 6-7)."""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from mi_controller.controller import DEFAULT_SETTINGS, MOVING_AIR_SETTINGS
from mi_fdm.params import DRIFT, params_hash
from mi_fdm.trim import trim
from mi_lab import matrix
from mi_lab.matrix import (
    Cell,
    FlightRow,
    MatrixError,
    MatrixSettings,
    StallError,
    StallWatchSimulator,
    air_of,
    failure_kind,
    matrix_cells,
    replanner_settings,
    summarize_cell,
    sweep_cells,
    wilson,
)
from mi_planner.interruption import TRIGGER_EXTENDED, TRIGGER_LITERAL
from mi_planner.profile import AGILE, REPORTED


def test_wilson_interval_matches_hand_values():
    # 8 of 10: centre (0.8 + 1.92/10) / 1.384 = 0.7168, half 0.2687 (z = 1.96)
    low, high = wilson(8, 10)
    assert low == pytest.approx(0.4902, abs=2e-4) and high == pytest.approx(0.9433, abs=2e-4)
    assert wilson(0, 20)[0] == 0.0 and wilson(20, 20)[1] == 1.0
    assert wilson(0, 20)[1] == pytest.approx(0.1611, abs=2e-4)
    assert all(math.isnan(v) for v in wilson(0, 0))


def test_cells_and_names_are_checked():
    cells = matrix_cells()
    assert len(cells) == 18 and cells[0] == Cell('gentle', 'calm', 'no_mi')
    assert [c.t_ab for c in sweep_cells()] == [0.1, 0.25, 0.5, 1.0, 2.5]
    with pytest.raises(MatrixError):
        Cell('gentle', 'stormy', 'no_mi')
    with pytest.raises(MatrixError):
        Cell('gentle', 'calm', 'mi', None)
    with pytest.raises(MatrixError):
        Cell('gentle', 'calm', 'no_mi', 0.0)
    assert MatrixSettings().seeds[0] == 10000 and not MatrixSettings().development
    assert MatrixSettings(fields=5, seed_base=98).development


def test_planners_map_onto_algorithm_1_settings():
    no_mi = replanner_settings(REPORTED, 'no_mi', 'reference')
    literal = replanner_settings(REPORTED, 'mi_literal', 'flown')
    extended = replanner_settings(REPORTED, 'mi_extended', 'reference')
    assert not no_mi.interruption and literal.interruption and extended.interruption
    assert (literal.trigger, extended.trigger) == (TRIGGER_LITERAL, TRIGGER_EXTENDED)
    assert literal.replan_from == 'flown' and extended.t_h == REPORTED.replanner.t_h


def test_air_is_seeded_and_only_moderate_changes_the_model():
    assert air_of('calm', 3, 0.01, 50.0) == (None, DRIFT)
    light, params = air_of('light', 3, 0.01, 50.0)
    assert params is DRIFT and light.settings.wind_ned == (0.0, 3.0, 0.0)
    assert light.settings.turbulence == 'light'
    a, pa = air_of('moderate', 3, 0.01, 50.0)
    b, pb = air_of('moderate', 3, 0.01, 50.0)
    c, pc = air_of('moderate', 4, 0.01, 50.0)
    assert np.hypot(*a.settings.wind_ned[:2]) == pytest.approx(6.0)
    assert a.settings.wind_ned == b.settings.wind_ned != c.settings.wind_ned
    assert params_hash(pa) == params_hash(pb) != params_hash(pc) != params_hash(DRIFT)
    np.testing.assert_array_equal(a.rows(0, 100), b.rows(0, 100))
    with pytest.raises(MatrixError):
        air_of('severe', 3, 0.01, 50.0)


def test_failure_kinds():
    assert failure_kind(None) == ''
    assert failure_kind('ground contact at t = 3.000 s') == 'ground'
    assert failure_kind('state became non-finite at t = 1.000 s') == 'divergence'
    assert failure_kind('stall: alpha above 15.5 deg for 0.50 s at t = 2.00 s') == 'stall'
    assert failure_kind('something else') == 'other'


def test_stall_watch_raises_after_stall_time_above_the_stall_angle():
    point = trim(22.0)
    sim = StallWatchSimulator(dt=0.01, stall_time=0.03)
    state = np.array(point.state, float)
    sim.reset(state, point.controls)
    for _ in range(20):  # in trim: no stall
        sim.step(point.controls)
    # alpha 30 deg: above the 15.5 deg stall angle for the first 4 steps
    speed = float(np.linalg.norm(state[3:6]))
    state[3:6] = speed * np.array([math.cos(0.52), 0.0, math.sin(0.52)])
    sim.reset(state, point.controls)
    command = np.array([-0.4, 0.0, 0.0, 1.0])
    with pytest.raises(StallError, match='stall'):
        for _ in range(50):
            sim.step(command)


def _row(seed: int, success: bool, failure: str = '') -> FlightRow:
    return FlightRow(seed=seed, success=success, reason='goal' if success else 'collision',
                     distance=750.0 if success else 300.0, mean_error=1.0 + seed % 2,
                     max_error=5.0 + seed, failure=failure, interruptions=1, wall=2.0)


def test_summary_row_has_the_issue_names():
    rows = [_row(0, True), _row(1, False, 'ground'), _row(2, True), _row(3, False, 'stall')]
    s = summarize_cell(Cell('gentle', 'light', 'mi_extended'), rows)
    row = s.row()
    assert list(row)[:11] == ['library', 'air', 'planner', 'fields', 'success', 'success_low',
                              'success_high', 'mean_distance_m', 'mean_error_m',
                              'max_error_m', 'fdm_failures']
    assert row['success'] == 0.5 and (row['success_low'], row['success_high']) == wilson(2, 4)
    assert row['mean_distance_m'] == 525.0 and row['mean_error_m'] == 1.5
    assert row['max_error_m'] == 8.0 and row['fdm_failures'] == 2
    assert row['fdm_failures_by_kind'] == {'ground': 1, 'divergence': 0, 'stall': 1,
                                           'other': 0}


def test_the_point_8_line_says_which_part_of_the_target_holds():
    """Success and error met, the 3x over no_mi missed: each part gets its own verdict."""
    extended = summarize_cell(Cell('agile', 'moderate', 'mi_extended'),
                              [_row(0, True), _row(2, True), _row(4, True), _row(6, False)])
    plain = summarize_cell(Cell('agile', 'moderate', 'no_mi'),
                           [_row(0, True), _row(2, True), _row(4, False), _row(6, False)])
    line = matrix.target_lines([extended, plain])[0]
    assert '(>= 70 %: met), mean error 1.00 m (<= 5 m: met), 1.50x no_mi (>= 3x: **missed**)' \
        in line
    worse = summarize_cell(Cell('agile', 'moderate', 'mi_extended'),
                           [_row(1, True), _row(3, False)])
    assert '(>= 70 %: **missed**), mean error 2.00 m (<= 5 m: met)' in matrix.target_lines(
        [worse, plain])[0]


def test_the_cache_key_ignores_the_profiles_own_replan_from(monkeypatch):
    """The matrix flies its own replan_from, never the profile's: the flights cached before the
    reported profile's default became 'flown' keep their key; the matrix's own setting is in
    it."""
    class Rows(list):
        library_id = 'L'

    monkeypatch.setattr(matrix, 'cell_libraries', lambda inputs: (Rows(), Rows([1, 2])))
    cell, inputs = Cell('gentle', 'calm', 'mi_extended'), matrix.CellInputs('a', 'b', None)
    keys = {matrix.fingerprint(inputs, cell, MatrixSettings(profile=dataclasses.replace(
        REPORTED, replanner=dataclasses.replace(REPORTED.replanner, replan_from=start))))
        for start in ('reference', 'flown')}
    assert len(keys) == 1
    assert matrix.fingerprint(inputs, cell, MatrixSettings(replan_from='reference')) not in keys


def test_the_cache_key_holds_later_replanner_fields_only_off_their_former_value(monkeypatch):
    """A replanner field added after flights were cached (the anchor, the deviation re-plan,
    the widened band) is in the key only away from the value those flights flew: at it, the
    key is the one that had no such field in it."""
    class Rows(list):
        library_id = 'L'

    monkeypatch.setattr(matrix, 'cell_libraries', lambda inputs: (Rows(), Rows([1, 2])))
    cell, inputs = Cell('agile', 'moderate', 'mi_extended'), matrix.CellInputs('a', 'b', None)

    former = dict(matrix.LATER_REPLANNER_FIELDS)

    def profile(**changes):
        return dataclasses.replace(REPORTED, replanner=dataclasses.replace(
            REPORTED.replanner, **{**former, **changes}))

    def key(**changes):
        return matrix.fingerprint(inputs, cell, MatrixSettings(profile=profile(**changes)))

    base = matrix._profile_key(profile())
    assert [name for name, _ in matrix.LATER_REPLANNER_FIELDS] == [
        'anchor', 'deviation_replan', 'widen_band_to_flown']
    assert all(f'{name}=' not in base for name, _ in matrix.LATER_REPLANNER_FIELDS)
    for name, other in (('anchor', 'segment'), ('deviation_replan', 10.0),
                        ('widen_band_to_flown', True)):
        assert f'{name}={other!r}' in matrix._profile_key(profile(**{name: other}))
        assert key(**{name: other}) != key()
    # the reported profile re-plans 10 m off the plan: its flights are not the former ones
    assert 'deviation_replan=10.0' in matrix._profile_key(REPORTED)


def test_each_library_flies_its_own_profile_unless_one_is_given(monkeypatch):
    """The agile cells fly the `agile` profile (its heuristic weight), the gentle ones
    `reported` under the key they always had; an explicit profile is flown by every cell, and
    the report names each library's profile."""
    class Rows(list):
        library_id = 'L'

    monkeypatch.setattr(matrix, 'cell_libraries', lambda inputs: (Rows(), Rows([1, 2])))
    inputs, settings = matrix.CellInputs('a', 'b', None), MatrixSettings()
    assert settings.profile_of('gentle') is REPORTED and settings.profile_of('agile') is AGILE
    assert AGILE.search.heuristic_weight > REPORTED.search.heuristic_weight
    gentle = Cell('gentle', 'calm', 'mi_extended')
    assert matrix.fingerprint(inputs, gentle, settings) == matrix.fingerprint(
        inputs, gentle, MatrixSettings(profile=REPORTED))
    agile = Cell('agile', 'calm', 'mi_extended')
    assert matrix.fingerprint(inputs, agile, settings) != matrix.fingerprint(
        inputs, agile, MatrixSettings(profile=REPORTED))
    assert MatrixSettings(profile=REPORTED).profile_of('agile') is REPORTED
    text = ' '.join(matrix._protocol(settings, ['gentle', 'agile']))
    assert 'gentle: profile `reported`' in text and 'heuristic weight 2' in text
    assert 'agile: profile `agile`' in text and 'heuristic weight 6' in text


def test_the_matrix_flies_the_moving_air_tuning_and_names_it(monkeypatch):
    """Every cell flies one controller, by default the moving-air tuning; a different tuning is
    a different cache key, and the report names the tuning flown."""
    class Rows(list):
        library_id = 'L'

    monkeypatch.setattr(matrix, 'cell_libraries', lambda inputs: (Rows(), Rows([1, 2])))
    inputs, cell = matrix.CellInputs('a', 'b', None), Cell('gentle', 'calm', 'mi_extended')
    assert MatrixSettings().controller is MOVING_AIR_SETTINGS
    assert matrix.fingerprint(inputs, cell, MatrixSettings()) != matrix.fingerprint(
        inputs, cell, MatrixSettings(controller=DEFAULT_SETTINGS))
    moving = ' '.join(matrix._protocol(MatrixSettings(), ['gentle']))
    assert "primitive tracker's `moving-air` tuning (along-track gain 2 1/s" in moving
    default = ' '.join(matrix._protocol(MatrixSettings(controller=DEFAULT_SETTINGS), ['gentle']))
    assert "`default` tuning" in default and 'energy-to-pitch fraction 0)' in default
    with pytest.raises(MatrixError, match='controller tuning must be one of default, '
                                          'moving-air'):
        matrix.matrix_command(1, 0, ['gentle'], ['calm'], ['no_mi'], 'flown', 0, 'agile', 0,
                              Path('unused'), [], controller='gusty')


def test_the_moving_air_tuning_tracks_closer_in_moderate_air():
    """The reason the matrix flies it: in moderate turbulence, 6 m/s of wind and a wrong model
    (development seeds 0-2, gentle, mi_extended) its FDM-to-plan error is well below the
    default tuning's on every field (development/controller.md: 6.91 -> 4.00 m over 100)."""
    cell = Cell('gentle', 'moderate', 'mi_extended')
    inputs = matrix.cell_inputs(cell)
    for seed in range(3):
        default, moving = (matrix.fly_cell_field(inputs, cell, seed, MatrixSettings(
            fields=1, seed_base=0, controller=c)) for c in (DEFAULT_SETTINGS,
                                                             MOVING_AIR_SETTINGS))
        assert moving.mean_error < 0.8 * default.mean_error, (seed, moving, default)
        assert not moving.failure


def test_run_cells_caches_each_flight_and_resumes(tmp_path, monkeypatch):
    flown = []

    def fake_fly(inputs, cell, seed, settings):
        flown.append((cell.key, seed))
        return _row(seed, seed % 2 == 0)

    monkeypatch.setattr(matrix, 'fly_cell_field', fake_fly)
    monkeypatch.setattr(matrix, 'cell_inputs', lambda cell: matrix.CellInputs('a', 'b', None))
    monkeypatch.setattr(matrix, 'fingerprint', lambda inputs, cell, settings: 'f' * 12)
    cells = [Cell('gentle', 'calm', 'no_mi'), Cell('gentle', 'calm', 'mi_extended')]
    settings = MatrixSettings(fields=3, seed_base=10000)
    done = []
    rows, new = matrix.run_cells(None, cells, settings, tmp_path, done.append)
    assert len(flown) == 6 and sum(done) == 6 and len(new) == 6
    assert flown[:2] == [(cells[0].key, 10000), (cells[1].key, 10000)]  # seed-major
    assert [r.seed for r in rows[cells[1]]] == [10000, 10001, 10002]
    # a longer run flies only the new seeds; the cached rows come back as they were
    flown.clear()
    more, new = matrix.run_cells(None, cells, dataclasses.replace(settings, fields=4), tmp_path)
    assert sorted(flown) == sorted((c.key, 10003) for c in cells)
    assert sorted(r.seed for r in new) == [10003, 10003]
    assert more[cells[0]][:3] == rows[cells[0]]
    cached = json.loads((tmp_path / f'{cells[0].key}-ffffffffffff' / '10001.json').read_text())
    assert cached['seed'] == 10001 and cached['success'] is False


def test_run_matrix_writes_the_reports(tmp_path, monkeypatch):
    monkeypatch.setattr(matrix, 'fly_cell_field',
                        lambda inputs, cell, seed, settings: _row(seed, seed % 3 != 0))
    monkeypatch.setattr(matrix, 'cell_inputs', lambda cell: matrix.CellInputs('a', 'b', None))
    monkeypatch.setattr(matrix, 'fingerprint', lambda inputs, cell, settings: 'f' * 12)
    monkeypatch.setattr(matrix, 'connection_count', lambda cell: 1000)
    cells = matrix_cells(['gentle'], ['calm'], ['no_mi', 'mi_extended'])
    result = matrix.run_matrix(cells, sweep_cells('gentle'), MatrixSettings(fields=3), tmp_path,
                               workers=0, notes=['a note'])
    assert [s.fields for s in result['matrix']] == [3, 3] and len(result['sweep']) == 5
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert [(c['library'], c['air'], c['planner']) for c in summary['cells']] == [
        ('gentle', 'calm', 'no_mi'), ('gentle', 'calm', 'mi_extended')]
    assert summary['cells'][0]['success'] == pytest.approx(2 / 3)
    text = (tmp_path / 'summary.md').read_text()
    assert 'a note' in text and 'steady wind is known' in text and '93.5 %' in text
    assert 'agile / moderate / mi_extended' in text and 'not measured' in text
    assert (tmp_path / 'matrix.png').stat().st_size > 0
    assert (tmp_path / 'sweep.png').stat().st_size > 0
    assert '| 0.25 | 1,000 | 3 |' in (tmp_path / 'sweep.md').read_text()
    assert result['flown'] == 2 * 3 + 5 * 3 and 'flew 21 flights' in text


def test_prune_cache_keeps_the_runs_cells_and_every_file_it_did_not_write(tmp_path,
                                                                          monkeypatch):
    monkeypatch.setattr(matrix, 'fly_cell_field',
                        lambda inputs, cell, seed, settings: _row(seed, True))
    monkeypatch.setattr(matrix, 'cell_inputs', lambda cell: matrix.CellInputs('a', 'b', None))
    monkeypatch.setattr(matrix, 'fingerprint',
                        lambda inputs, cell, settings: f'{settings.fields:012x}')
    cells = matrix_cells(['gentle'], ['calm'], ['no_mi', 'mi_extended'])
    cache = tmp_path / 'cache'
    matrix.run_matrix(cells, [], MatrixSettings(fields=2), tmp_path, workers=0)  # old settings
    stale = cache / f'{cells[0].key}-{2:012x}'
    (stale / 'notes.txt').write_text('mine')  # a file the matrix did not write
    (cache / 'README.md').write_text('mine')
    (cache / 'agile-moderate-mi_extended-tab0.5-0123456789ab').mkdir()  # another run's
    (cache / 'agile-moderate-mi_extended-tab0.5-0123456789ab' / '10000.json').write_text('{}')
    result = matrix.run_matrix(cells, [], MatrixSettings(fields=3), tmp_path, workers=0)
    assert result['pruned'] == (0, 0, 0)  # pruning only when asked
    result = matrix.run_matrix(cells, [], MatrixSettings(fields=3), tmp_path, workers=0,
                               prune=True)
    assert result['flown'] == 0 and result['pruned'][:2] == (2, 2 * 2 + 1)
    assert result['pruned'][2] > 0
    assert sorted(p.name for p in cache.iterdir()) == sorted(
        ['README.md', stale.name] + [f'{c.key}-{3:012x}' for c in cells])
    assert [p.name for p in stale.iterdir()] == ['notes.txt']
    assert len(list((cache / f'{cells[1].key}-{3:012x}').glob('*.json'))) == 3


def test_the_wall_time_projection_counts_only_the_flights_flown(tmp_path, monkeypatch):
    monkeypatch.setattr(matrix, 'fly_cell_field',
                        lambda inputs, cell, seed, settings: _row(seed, True))
    monkeypatch.setattr(matrix, 'cell_inputs', lambda cell: matrix.CellInputs('a', 'b', None))
    monkeypatch.setattr(matrix, 'fingerprint', lambda inputs, cell, settings: 'f' * 12)
    cells = matrix_cells(['gentle'], ['calm'], ['no_mi'])
    settings = MatrixSettings(fields=2)
    matrix.run_matrix(cells, [], settings, tmp_path, workers=0)
    again = matrix.run_matrix(cells, [], settings, tmp_path, workers=0)
    assert again['flown'] == 0
    assert 'flew none' in (tmp_path / 'summary.md').read_text()  # the cached 2 s are no measure
    lines = matrix.wall_lines([_row(1, True)] * 10, workers=2, wall=10.0)  # 1 s per flight
    assert 'about 60 min from nothing (target <= 60 min: met)' in lines[0]
    assert '2.00 s in one worker' in lines[0]
