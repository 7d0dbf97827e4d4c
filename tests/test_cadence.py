"""mi_common.cadence: the decision states on integer-ns sim time (issue 16 point 1)."""

import pytest

from mi_common.cadence import Cadence
from mi_common.errors import MiError

MS = 1_000_000  # [ns]


def test_lockstep_states_are_due_on_the_multiples_of_the_period_only():
    cadence = Cadence(0.1)
    due = [k for k in range(101) if cadence.due(10 * k * MS)]
    assert due == list(range(0, 101, 10))  # 0.1 s on float sums drifted to 0.11 s
    assert all(cadence.on_grid(100 * k * MS) for k in range(10))
    assert not cadence.on_grid(10 * MS)


def test_a_lost_decision_state_moves_the_decision_to_the_next_state():
    cadence = Cadence(0.1)
    assert cadence.due(0) and not cadence.due(90 * MS)
    assert cadence.due(110 * MS)  # 100 ms lost (real time)
    assert not cadence.due(190 * MS) and cadence.due(200 * MS)


def test_a_reoffered_decision_state_is_not_due_again():
    cadence = Cadence(0.1)
    assert cadence.due(0)
    assert not cadence.due(0)  # answered again, not decided again
    with pytest.raises(MiError, match='decision period must be > 0 s'):
        Cadence(0.0)
