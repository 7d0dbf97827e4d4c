"""mi_fdm.params: the Drift's numbers, the limits shared with ControlSurfaces.msg, the hash."""

import dataclasses
import math
import re
from pathlib import Path

import pytest

from mi_fdm.model import FIELDS, params_array
from mi_fdm.params import DRIFT, DriftParams, params_hash

MSG = Path(__file__).resolve().parents[1] / 'src/mi_interfaces/msg/ControlSurfaces.msg'


def _msg_constants() -> dict[str, float]:
    pattern = re.compile(r'^\s*float64\s+([A-Z_]+)\s*=\s*([-+0-9.eE]+)')
    return {m.group(1): float(m.group(2)) for line in MSG.read_text().splitlines()
            if (m := pattern.match(line))}


def test_control_surface_limits_equal_the_message_constants():
    constants = _msg_constants()
    assert constants == {
        'ELEVATOR_LIMIT': DRIFT.elevator_limit, 'AILERON_LIMIT': DRIFT.aileron_limit,
        'RUDDER_LIMIT': DRIFT.rudder_limit, 'THROTTLE_MIN': DRIFT.throttle_min,
        'THROTTLE_MAX': DRIFT.throttle_max,
    }
    assert DRIFT.elevator_limit == pytest.approx(math.radians(25.0), abs=1e-4)


def test_paper_figures():
    assert DRIFT.mass == 0.25
    assert DRIFT.wing_span == 0.87
    assert DRIFT.thrust_to_weight == 0.3
    assert DRIFT.wing_chord == pytest.approx(DRIFT.wing_area / DRIFT.wing_span, rel=1e-3)


def test_hash_is_stable_and_changes_with_any_field():
    assert params_hash(DriftParams()) == params_hash(DRIFT)
    assert re.fullmatch(r'[0-9a-f]{64}', params_hash(DRIFT))
    seen = {params_hash(DRIFT)}
    for field in dataclasses.fields(DriftParams):
        changed = dataclasses.replace(DRIFT, **{field.name: getattr(DRIFT, field.name) * 1.01
                                                + 1e-6})
        seen.add(params_hash(changed))
    assert len(seen) == len(dataclasses.fields(DriftParams)) + 1


def test_numba_array_layout_covers_every_field_in_order():
    assert set(FIELDS) == {f.name for f in dataclasses.fields(DriftParams)}
    array = params_array(DRIFT)
    for index, name in enumerate(FIELDS):
        assert array[index] == getattr(DRIFT, name)


def test_params_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        DRIFT.mass = 1.0
