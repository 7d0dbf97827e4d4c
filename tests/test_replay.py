"""Record and replay: the committed example flight (bags/examples/seed3_300m, one interruption)
replayed state by state into a fresh planner process gives the recorded plans and
InterruptionEvents (ids, stamps, primitive ids, switch samples); a planner with other settings
does not (the comparison can fail).

If the planner or its libraries change on purpose, regenerate the example with
bags/examples/make_example.sh.
"""

import json
import shutil
from pathlib import Path

import pytest

pytestmark = [pytest.mark.graph, pytest.mark.slow]

EXAMPLE = Path(__file__).resolve().parents[1] / 'bags' / 'examples' / 'seed3_300m'


def test_the_example_bag_holds_one_interruption():
    outcome = json.loads((EXAMPLE / 'summary.json').read_text())['outcome']
    assert outcome['crossed'] and outcome['interruptions'] == 1


def test_replaying_the_example_into_a_fresh_planner_reproduces_plans_and_events(graph):
    process = graph.run(graph.mi('replay-planner', str(EXAMPLE / 'bag')), 'replay', 120)
    out = process.stdout()
    assert process.returncode == 0, (f'replay differs: regenerate the example with '
                                     f'bags/examples/make_example.sh if intended\n'
                                     f'{process.describe()}')
    assert 'plans: 3 recorded, 3 replayed' in out
    assert 'interruption events: 1 recorded, 1 replayed' in out
    assert out.rstrip().endswith('identical')


def test_a_planner_with_other_settings_is_told_apart(graph, tmp_path):
    run = tmp_path / 'run'
    shutil.copytree(EXAMPLE, run)
    summary = json.loads((run / 'summary.json').read_text())
    summary['run']['planner_parameters']['interruption'] = False
    (run / 'summary.json').write_text(json.dumps(summary))
    process = graph.run(graph.mi('replay-planner', str(run / 'bag')), 'replay', 120)
    assert process.returncode == 1, process.describe()
    assert 'DIFFERENT' in process.stdout()
