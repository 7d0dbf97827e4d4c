"""Primitive library: the committed default library, the file format, and the builder."""

import math

import numpy as np
import pytest

from mi_common.fileio import FileExistsRefusedError
from mi_fdm.params import DRIFT, params_hash
from mi_lab import library_builder as builder
from mi_planner.errors import LibraryError
from mi_planner.library import (
    DEFAULT_LIBRARY,
    KIND_FIGHTER,
    KIND_MANEUVER,
    Library,
    load_library,
    save_library,
)


@pytest.fixture(scope='module')
def library() -> Library:
    return load_library(DEFAULT_LIBRARY, fdm_hash=params_hash(DRIFT))


def test_default_library_matches_the_flight_model_and_the_paper_sizes(library):
    assert len(library.trims) >= 11
    assert len(library.maneuvers) >= 255
    fighters = {m.name for m in library.maneuvers if m.kind == KIND_FIGHTER}
    assert fighters == {'loop', 'immelmann', 'barrel_roll'}
    assert library.sample_period == pytest.approx(0.1)


def test_every_ordered_trim_pair_has_a_maneuver(library):
    pairs = {(m.start_trim, m.end_trim) for m in library.maneuvers}
    n = len(library.trims)
    assert {(a, b) for a in range(n) for b in range(n) if a != b} <= pairs


def reachable_trims(library: Library, start: int) -> set[int]:
    """Trims reachable from `start` by chaining searched maneuvers (breadth first over
    `maneuvers_from`, what Hybrid A* expands; fighter maneuvers are not searched)."""
    seen, frontier = {start}, [start]
    while frontier:
        trim = frontier.pop()
        for m in library.maneuvers_from(trim):
            assert m.kind == KIND_MANEUVER and m.start_trim == trim
            if m.end_trim not in seen:
                seen.add(m.end_trim)
                frontier.append(m.end_trim)
    return seen


def test_every_trim_is_reachable_from_every_other_through_searched_maneuvers(library):
    every = set(range(len(library.trims)))
    assert [t.id for t in library.trims] == sorted(every)
    for trim in library.trims:
        assert library.maneuvers_from(trim.id), f'no maneuver out of {trim.name}'
        assert any(m.end_trim == trim.id for m in library.maneuvers
                   if m.kind == KIND_MANEUVER and m.start_trim != trim.id), \
            f'no maneuver into {trim.name}'
        missing = every - reachable_trims(library, trim.id)
        assert not missing, (f'from {trim.name} no chain of maneuvers reaches '
                             f'{[library.trims[i].name for i in sorted(missing)]}')


def test_the_three_basic_fighter_maneuvers_start_and_end_in_existing_level_trims(library):
    fighters = [m for m in library.maneuvers if m.kind == KIND_FIGHTER]
    assert sorted(m.name for m in fighters) == ['barrel_roll', 'immelmann', 'loop']
    every = set(range(len(library.trims)))
    for m in fighters:
        assert m.start_trim in every and m.end_trim in every, m.name
        for end in (library.trims[m.start_trim], library.trims[m.end_trim]):
            # wings level, neither climbing nor turning: the 22 m/s cruise trim today
            assert abs(end.turn_rate) < 1e-6 and abs(end.flight_path_angle) < 1e-6, \
                (m.name, end.name)
            assert end.airspeed == pytest.approx(22.0, abs=0.5), (m.name, end.name)
        # the planner can bring the aircraft into the BFM's start trim from any trim and
        # take it from the BFM's end trim to any trim
        assert all(m.start_trim in reachable_trims(library, t) for t in every), m.name
        assert reachable_trims(library, m.end_trim) == every, m.name
        assert m.duration > 3.0 and m.samples == round(m.duration / library.sample_period) + 1


def test_maneuvers_start_in_their_start_trim_and_end_in_their_end_trim(library):
    tolerance = builder.EndTolerance()
    for m in library.maneuvers:
        assert np.allclose(m.position[0], 0.0) and abs(m.heading[0]) < 1e-9, m.name
        start, end = library.trims[m.start_trim], library.trims[m.end_trim]
        assert tolerance.within(m.state[:1], start.x9)[0], f'{m.name} start'
        assert tolerance.within(m.state[-1:], end.x9)[0], f'{m.name} end'
        assert np.allclose(np.diff(m.time), library.sample_period), m.name


def test_loop_turns_the_pitch_attitude_through_a_full_circle(library):
    loop = next(m for m in library.maneuvers if m.name == 'loop')
    # body pitch rate integrated over the maneuver: one full turn (2 pi) within 20 deg
    pitched = np.sum(loop.state[:-1, 7] * np.diff(loop.time))
    assert pitched == pytest.approx(2 * math.pi, abs=math.radians(20))
    immelmann = next(m for m in library.maneuvers if m.name == 'immelmann')
    assert abs(math.degrees(immelmann.heading[-1])) == pytest.approx(180, abs=15)
    assert immelmann.position[-1, 2] < -10  # ends higher than it started (NED z up is negative)


def test_round_trip_keeps_every_array(library, tmp_path):
    path = tmp_path / 'lib.npz'
    save_library(path, library)
    again = load_library(path, fdm_hash=library.fdm_hash)
    assert again.library_id == library.library_id
    for a, b in zip(library.maneuvers, again.maneuvers, strict=True):
        assert a.name == b.name and a.kind == b.kind
        np.testing.assert_array_equal(a.state, b.state)


def test_refuses_to_overwrite_without_asking(library, tmp_path):
    path = tmp_path / 'lib.npz'
    save_library(path, library)
    with pytest.raises(FileExistsRefusedError, match='exists'):
        save_library(path, library)
    save_library(path, library, overwrite=True)


@pytest.mark.parametrize('damage, message', [
    (lambda b: b[: len(b) // 2], 'truncated or corrupt'),
    (lambda b: b'not a zip at all', 'truncated or corrupt'),
])
def test_damaged_files_give_a_clear_error(library, tmp_path, damage, message):
    path = tmp_path / 'lib.npz'
    save_library(path, library)
    path.write_bytes(damage(path.read_bytes()))
    with pytest.raises(LibraryError, match=message):
        load_library(path)


def test_library_of_other_fdm_parameters_is_refused(library, tmp_path):
    path = tmp_path / 'lib.npz'
    save_library(path, library)
    with pytest.raises(LibraryError, match='other FDM parameters'):
        load_library(path, fdm_hash='0' * 64)


def test_missing_file_names_the_path(tmp_path):
    with pytest.raises(LibraryError, match='no such primitive library file'):
        load_library(tmp_path / 'nothing.npz')


def test_builder_flies_a_transition_into_its_end_trim():
    settings = builder.BuilderSettings()
    trims = builder.solve_trims(builder.LIBRARY_TRIMS, altitude=settings.altitude)
    design = builder.ManeuverDesign('level_to_right_turn', ('level_v22', 'turn_r45_v22'),
                                    (0.5,), 1.0)
    maneuver = builder.fly_design(design, trims, settings, (2, 8))
    assert not isinstance(maneuver, str), maneuver
    end = trims['turn_r45_v22']
    assert maneuver.state[-1, 2] == pytest.approx(end.phi, abs=settings.tolerance.phi)
    assert maneuver.heading[-1] > math.radians(20)  # turning right
    mean_error, max_error = builder.refly_error(maneuver, trims['level_v22'])
    assert max_error < 2.0 and mean_error < max_error
