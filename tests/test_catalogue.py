"""The controller's catalogue of the primitive library (mi_common.catalogue) and the check of
a plan's primitives against it (mi_controller.conversions.check_plan_library)."""

import copy
from pathlib import Path

import numpy as np
import pytest

from mi_common.catalogue import KIND_FIGHTER, read_catalogue
from mi_common.errors import FileFormatError, InvalidMessageError
from mi_common.fileio import package_path
from mi_controller.conversions import check_plan_library, reference_from_msg
from mi_interfaces.msg import PrimitiveSegment
from mi_planner.conversions import plan_msg
from mi_planner.library import DEFAULT_LIBRARY, load_library
from mi_planner.plan import Plan, maneuver_segment, sample_plan, trim_segment


@pytest.fixture(scope='module')
def library():
    return load_library(Path(DEFAULT_LIBRARY))


@pytest.fixture(scope='module')
def catalogue():
    return read_catalogue(package_path('package://mi_planner/data/library.npz'))


def test_the_catalogue_is_the_library_s_table_of_contents(library, catalogue):
    assert catalogue.library_id == library.library_id
    assert catalogue.trim_count == len(library.trims)
    assert catalogue.maneuver_kinds == tuple(m.kind for m in library.maneuvers)
    assert catalogue.maneuver_trims == tuple((m.start_trim, m.end_trim)
                                             for m in library.maneuvers)
    assert catalogue.maneuver_samples == tuple(m.samples for m in library.maneuvers)


@pytest.fixture(scope='module')
def plan(library):
    """A planner's MotionPlan: a trim, a maneuver out of it, its end trim, and a fighter one."""
    turn = next(m for m in library.maneuvers if m.kind != KIND_FIGHTER)
    fighter = next(m for m in library.maneuvers if m.kind == KIND_FIGHTER)
    origin = np.array([0.0, 0.0, -50.0])
    segments = [trim_segment(library, turn.start_trim, 0.0, 1.0, origin, 0.0)]
    segments.append(maneuver_segment(library, turn.id, 0, turn.samples - 1, 1.0, origin, 0.0))
    segments.append(trim_segment(library, turn.end_trim, segments[-1].end_time, 1.0, origin,
                                 0.0))
    segments.append(maneuver_segment(library, fighter.id, 3, fighter.samples - 1,
                                     segments[-1].end_time, origin, 0.0))
    p = Plan(segments=tuple(segments), start_time=2.0, library_id=library.library_id,
             sample_period=library.sample_period, reaches_goal=False, plan_id=4)
    return plan_msg(p, sample_plan(p, library), 'map')


def test_a_plan_of_the_library_passes(plan, catalogue):
    check_plan_library(plan, catalogue)
    reference_from_msg(plan)


def _set(name, value, segment=1):
    def spoil(plan):
        setattr(plan.segments[segment], name, value)
    return spoil


@pytest.mark.parametrize(('field', 'spoil'), [
    ('library_id', lambda plan: setattr(plan, 'library_id', '0123456789abcdef')),
    ('segments.primitive_id', _set('primitive_id', 60_000, segment=0)),  # no such trim
    ('segments.primitive_id', _set('primitive_id', 60_000)),             # no such maneuver
    ('segments.kind', _set('kind', PrimitiveSegment.FIGHTER)),           # a maneuver, not one
    ('segments.kind', _set('kind', 7)),
    ('segments.last_sample', _set('last_sample', 100_000)),              # past its end
    ('segments.start_trim', _set('end_trim', 60_000)),
    ('segments.start_trim', _set('start_trim', 1, segment=0)),  # a trim runs in itself
])
def test_plans_naming_what_the_library_has_not_are_refused(plan, catalogue, field, spoil):
    bad = copy.deepcopy(plan)
    spoil(bad)
    with pytest.raises(InvalidMessageError) as caught:
        check_plan_library(bad, catalogue)
    assert caught.value.field == field


def test_a_bad_library_file_is_refused_in_one_line(tmp_path):
    data = Path(DEFAULT_LIBRARY).read_bytes()
    truncated = tmp_path / 'truncated.npz'
    truncated.write_bytes(data[:len(data) // 2])
    for path in (truncated, tmp_path / 'missing.npz'):
        with pytest.raises(FileFormatError) as caught:
            read_catalogue(path)
        assert str(path) in str(caught.value) and '\n' not in str(caught.value)
