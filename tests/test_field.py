"""mi_sensor.field: the paper's random fields, their YAML files and every validation error."""

import math

import numpy as np
import pytest
import yaml

from mi_common.fileio import FileExistsRefusedError
from mi_sensor.errors import FieldError
from mi_sensor.field import (
    Field,
    FieldSettings,
    dump_field,
    field_from_seed,
    field_to_dict,
    generate_field,
    load_field,
    save_field,
)
from mi_sensor.geometry import Circle, ObstacleSet, Segment

SEEDS = range(200)


def test_same_seed_same_field_other_seed_other_field():
    assert field_from_seed(11) == field_from_seed(11)
    assert dump_field(field_from_seed(11)) == dump_field(field_from_seed(11))
    assert field_from_seed(11).obstacles != field_from_seed(12).obstacles
    # The generator itself is the source of randomness: equal states, equal fields.
    a = generate_field(np.random.default_rng(5))
    b = generate_field(np.random.default_rng(5))
    assert a == b


def test_counts_sizes_placement_and_free_start_over_many_seeds():
    radii, lengths = [], []
    for seed in SEEDS:
        field = field_from_seed(seed)
        circles = [o for o in field.obstacles if isinstance(o, Circle)]
        walls = [o for o in field.obstacles if isinstance(o, Segment)]
        assert len(circles) == 3 and len(walls) == 4
        assert [o.id for o in field.obstacles] == list(range(7))
        radii += [c.radius for c in circles]
        lengths += [w.length for w in walls]
        centres = [(c.cx, c.cy) for c in circles]
        centres += [((w.x0 + w.x1) / 2, (w.y0 + w.y1) / 2) for w in walls]
        assert field.inside_corridor(np.array(centres)).all()
        clearance = field.obstacle_set().min_clearance(np.zeros((1, 2)))[0]
        assert clearance >= 100.0, f'seed {seed}: an obstacle {clearance:.1f} m from the start'
    assert 30.0 <= min(radii) < 35.0 and 95.0 < max(radii) <= 100.0
    assert 60.0 <= min(lengths) < 70.0 and 190.0 < max(lengths) <= 200.0


def test_corridor_and_conventions():
    field = field_from_seed(0)
    assert field.corridor == (0.0, -200.0, 750.0, 200.0)
    assert field.start_altitude == 50.0 and field.seed == 0
    inside = field.inside_corridor(np.array([[0.0, 0.0], [750.0, 200.0], [-0.1, 0.0],
                                             [100.0, 200.1]]))
    assert inside.tolist() == [True, True, False, False]


def test_settings_change_the_field_and_impossible_settings_fail():
    narrow = field_from_seed(3, FieldSettings(width=300.0, circle_count=1, segment_count=2))
    assert len(narrow.obstacles) == 3 and narrow.width == 300.0
    with pytest.raises(FieldError, match='no obstacle placement'):
        field_from_seed(3, FieldSettings(length=150.0, width=100.0, start_clearance=400.0,
                                         max_draws=50))
    with pytest.raises(FieldError, match='circle_radius_max < circle_radius_min'):
        FieldSettings(circle_radius_min=50.0, circle_radius_max=40.0)
    with pytest.raises(FieldError, match='width must be > 0'):
        FieldSettings(width=0.0)


def test_save_load_round_trip_is_exact(tmp_path):
    field = field_from_seed(42)
    path = tmp_path / 'field.yaml'
    save_field(field, path)
    assert load_field(path) == field
    assert [p.name for p in tmp_path.iterdir()] == ['field.yaml']  # no temporary left


def test_save_refuses_to_overwrite_unless_asked(tmp_path):
    path = tmp_path / 'field.yaml'
    save_field(field_from_seed(1), path)
    with pytest.raises(FileExistsRefusedError):
        save_field(field_from_seed(2), path)
    assert load_field(path).seed == 1
    save_field(field_from_seed(2), path, overwrite=True)
    assert load_field(path).seed == 2


def _mutated(change):
    data = field_to_dict(field_from_seed(7))
    change(data)
    return data


def _set(path, value):
    def change(data):
        target = data
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
    return change


def _delete(path):
    def change(data):
        target = data
        for key in path[:-1]:
            target = target[key]
        del target[path[-1]]
    return change


@pytest.mark.parametrize(('change', 'words'), [
    (_set(('version',), 2), 'version: expected 1, got 2'),
    (_set(('format',), 'other'), "format: expected 'mi_obstacle_field'"),
    (_set(('colour',), 'red'), "unknown key 'colour'"),
    (_delete(('width',)), "missing key 'width'"),
    (_set(('length',), math.nan), 'length: must be finite'),
    (_set(('length',), -750.0), 'length must be > 0'),
    (_set(('width',), 'wide'), "width: expected a number, got 'wide'"),
    (_set(('seed',), 1.5), 'seed: expected an integer'),
    (_set(('obstacles',), {'a': 1}), 'obstacles: expected a list'),
    (_set(('obstacles', 0, 'radius'), -5.0), r'obstacles\[0\]: circle 0: radius must be > 0'),
    (_set(('obstacles', 1, 'radius'), 0.0), r'obstacles\[1\]: circle 1: radius must be > 0'),
    (_set(('obstacles', 2, 'cx'), math.inf), r'obstacles\[2\].cx: must be finite'),
    (_set(('obstacles', 3, 'y1'), math.nan), r'obstacles\[3\].y1: must be finite'),
    (_set(('obstacles', 4, 'type'), 'cone'), r'obstacles\[4\].type: expected circle or segment'),
    (_set(('obstacles', 4, 'height'), 3.0), r"obstacles\[4\]: unknown key 'height'"),
    (_delete(('obstacles', 5, 'x0')), r"obstacles\[5\]: missing key 'x0'"),
    (_set(('obstacles', 5, 'id'), 'five'), r'obstacles\[5\].id: expected an integer'),
    (_set(('obstacles', 6, 'id'), 0), 'duplicate obstacle id 0'),
])
def test_every_validation_error_names_the_key(tmp_path, change, words):
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(_mutated(change)))
    with pytest.raises(FieldError, match=words) as caught:
        load_field(path)
    assert str(caught.value).startswith(str(path))
    assert '\n' not in str(caught.value)


def test_zero_length_wall_in_a_file_is_rejected(tmp_path):
    def collapse(data):
        wall = data['obstacles'][3]
        wall['x1'], wall['y1'] = wall['x0'], wall['y0']
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(_mutated(collapse)))
    with pytest.raises(FieldError, match=r'obstacles\[3\]: segment 3: zero length'):
        load_field(path)


def test_yaml_nan_spelling_and_broken_files(tmp_path):
    path = tmp_path / 'nan.yaml'
    path.write_text(dump_field(field_from_seed(7)).replace('width: 400.0', 'width: .nan'))
    with pytest.raises(FieldError, match='width: must be finite'):
        load_field(path)
    path.write_text('obstacles: [unclosed')
    with pytest.raises(FieldError, match='not valid YAML'):
        load_field(path)
    path.write_text('- just a list\n')
    with pytest.raises(FieldError, match='expected a mapping'):
        load_field(path)
    with pytest.raises(FieldError, match='cannot read'):
        load_field(tmp_path / 'missing.yaml')


def test_hand_made_field_is_ordered_by_id_and_queryable():
    field = Field(300.0, 200.0, 30.0, (Segment(5, 100.0, -50.0, 100.0, 50.0),
                                       Circle(2, 200.0, 0.0, 20.0)))
    assert [o.id for o in field.obstacles] == [2, 5]
    assert isinstance(field.obstacle_set(), ObstacleSet)
    assert field.obstacle_set().first_collision(np.array([[0.0, 0.0], [300.0, 0.0]])) == 1
