"""The agile primitive library (issue 13): the committed file, its build, `mi library info`."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mi_common.catalogue import read_catalogue
from mi_fdm.params import DRIFT, params_hash
from mi_lab.agile_builder import AGILE_TRIMS, build_agile_library, load_violation
from mi_lab.library_builder import EndTolerance
from mi_lab.library_figures import INFO_KEYS, load_factor_function
from mi_lab.trajectory_optimization import LoadLimits
from mi_planner.library import (
    AGILE_LIBRARY,
    DEFAULT_CONNECTIONS,
    DEFAULT_LIBRARY,
    Library,
    load_library,
    resolve_library,
)

pytestmark = pytest.mark.skipif(not AGILE_LIBRARY.is_file(),
                                reason='no agile library (mi library build --kind agile)')


@pytest.fixture(scope='module')
def agile() -> Library:
    return load_library(AGILE_LIBRARY, fdm_hash=params_hash(DRIFT))


def _mi(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'mi_bringup.cli', *args], capture_output=True,
                          text=True, timeout=300)


def test_names_resolve_to_the_two_committed_libraries():
    assert resolve_library('gentle') == DEFAULT_LIBRARY
    assert resolve_library('agile') == AGILE_LIBRARY
    assert resolve_library('some/file.npz') == Path('some/file.npz')


def test_the_agile_library_is_read_by_the_planner_and_the_controller(agile):
    assert [t.name for t in agile.trims] == [s.name for s in AGILE_TRIMS]
    assert agile.maneuvers and agile.sample_period == pytest.approx(0.1)
    catalogue = read_catalogue(AGILE_LIBRARY)
    assert catalogue.library_id == agile.library_id
    assert catalogue.maneuver_samples == tuple(m.samples for m in agile.maneuvers)


def test_every_agile_maneuver_starts_and_ends_within_the_trim_tolerance(agile):
    tolerance = EndTolerance()
    for m in agile.maneuvers:
        for sample, trim in ((0, agile.trims[m.start_trim]), (-1, agile.trims[m.end_trim])):
            target = trim.x9.copy()
            target[4] = m.state[sample, 4]  # heading is a symmetry
            assert tolerance.within(m.state[sample:][:1], target)[0], (m.name, sample)
        assert m.time[0] == 0.0 and np.all(np.diff(m.time) > 0)
        np.testing.assert_allclose(m.position[0], 0.0, atol=1e-9)


def test_every_agile_maneuver_flies_within_the_structural_load_limits(agile):
    """At every stored (flown) sample -1.5 g <= n <= 4 g; the check that drops a maneuver at
    build time says why when the limits are tighter than what was flown."""
    limits = LoadLimits()
    assert agile.info['load_limits_g'] == [limits.negative, limits.positive]
    n = load_factor_function()
    altitude = agile.info['altitude']
    assert [m.name for m in agile.maneuvers
            if load_violation(m, limits, altitude, load_function=n)] == []
    turn = next(m for m in agile.maneuvers if m.name.startswith('turn180_'))
    reason = load_violation(turn, LoadLimits(positive=2.0), altitude, load_function=n)
    assert reason.startswith('flown load factor ') and reason.endswith(' outside -1.5..2 g')


def test_agile_reversals_are_at_least_twice_as_fast_as_the_gentle_ones(agile):
    reversals = [m.duration for m in agile.maneuvers
                 if abs(abs(m.heading[-1]) - math.pi) <= math.radians(10)]
    assert reversals and min(reversals) <= 3.4


def test_info_json_has_exactly_the_issue_keys():
    result = _mi('library', 'info', '--json', 'agile')
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout)
    assert tuple(figures) == INFO_KEYS
    assert figures['maneuvers'] == len(load_library(AGILE_LIBRARY).maneuvers)
    # issue 13 point 5's targets
    assert figures['maneuvers'] >= 255 and figures['frac_aggressive'] >= 0.33
    assert figures['reversal180_s'] <= 3.4 and figures['peak_load_factor'] <= 4.0


def test_corrupt_and_foreign_agile_files_give_one_line_errors(tmp_path):
    data = AGILE_LIBRARY.read_bytes()
    truncated = tmp_path / 'agile_truncated.npz'
    truncated.write_bytes(data[:len(data) // 2])
    flipped = tmp_path / 'agile_flipped.npz'
    flipped.write_bytes(data[:-200] + bytes(b ^ 0xFF for b in data[-200:]))
    for bad in (truncated, flipped, DEFAULT_CONNECTIONS):
        if not bad.is_file():
            continue
        result = _mi('library', 'info', '--json', str(bad))
        assert result.returncode != 0
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and 'Traceback' not in result.stderr, result.stderr
        assert bad.name in lines[0]


def test_the_build_caches_each_design_and_resumes_from_the_cache(tmp_path):
    """One design built into an empty cache; a second build (workers 0: nothing new) assembles
    the same library from the cache alone."""
    def one(design) -> bool:
        return design.problem.name == 'level_v22_to_turn_r45_v22'

    first, reports = build_agile_library(tmp_path, workers=1, select=one)
    assert [r.name for r in reports] == ['level_v22_to_turn_r45_v22']
    assert reports[0].ipopt_status == 'Solve_Succeeded' and reports[0].kept, reports[0]
    again, cached = build_agile_library(tmp_path, workers=0, select=one)
    assert cached == reports
    assert again.library_id == first.library_id
