"""Short soak (bench/soak.py runs the 30-minute one): a 60 s lockstep flight over a long field
with a bag recorder loses no message and grows no node's memory (README "Reliability")."""

import pytest
from support.flight import PUBLISHED_AS, run_soak

from mi_planner.profile import REPORTED

pytestmark = [pytest.mark.graph, pytest.mark.slow]

SIM_TIME = 60.0      # [s]
RSS_BOUND = 10_240   # [KiB] growth allowed per node after the first 20 s of sim time
DECISION_STEPS = round(REPORTED.decision_period * 100)  # FDM steps between decision states


def test_a_minute_of_lockstep_flight_loses_nothing_and_leaks_nothing(graph, tmp_path):
    result = run_soak(graph, SIM_TIME, tmp_path / 'bag')
    assert result.final_step == round(SIM_TIME * 100)
    assert (result.state_steps_missing, result.state_steps_repeated) == (0, 0)
    for topic in (*PUBLISHED_AS, '/lockstep/ack'):
        assert result.bag_counts.get(topic, 0) == result.published[topic], topic
    # sensor and planner answer every decision state, 0 and the last included
    assert result.bag_counts['/lockstep/ack'] >= 2 * (result.final_step // DECISION_STEPS + 1)
    assert result.bag_counts['/controls'] >= result.final_step
    assert not result.collided and result.x_north > 0.9 * 22.0 * SIM_TIME
    growth = result.rss_growth(after=20.0)
    assert set(growth) == {'fdm', 'sensor', 'planner', 'controller'}
    assert all(kib < RSS_BOUND for kib in growth.values()), growth
