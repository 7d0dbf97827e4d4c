"""`mi run`'s options without a graph: `--set` as `mi launch`'s (one parser), a negative field
seed and a start inside an obstacle's bumper refused in one line before anything starts."""

import subprocess
import sys

import pytest

from mi_bringup.graph_nodes import LaunchError
from mi_bringup.run_commands import RunError, RunOptions, check_start, node_parameters
from mi_sensor.field import Field, dump_field
from mi_sensor.geometry import Circle, Segment


def _field(*obstacles) -> Field:
    return Field(300.0, 400.0, 50.0, tuple(obstacles), None)


def _mi(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'mi_bringup.cli', *args], capture_output=True,
                          text=True, timeout=120, cwd=cwd)


def test_set_overrides_are_typed_and_applied_after_what_mi_run_sets():
    options = RunOptions(overrides=('fdm.clock_period=1', 'planner.t_h=2',
                                    'fdm.lockstep_timeout=1'))
    parameters = node_parameters(options, _field())
    assert parameters['fdm']['clock_period'] == 1
    assert parameters['planner']['t_h'] == 2.0 and type(parameters['planner']['t_h']) is float
    assert parameters['fdm']['lockstep_timeout'] == 1.0  # mi run sets 5 s; --set wins
    assert options.describe()['overrides'] == list(options.overrides)
    # what the summary keeps for replay-planner holds the override
    assert node_parameters(RunOptions(), _field())['planner']['t_h'] == 1.0


def test_the_controller_tuning_sets_the_fields_it_changes_before_set_overrides():
    from mi_bringup.harness_compare import _settings, effective_parameters
    from mi_controller.controller import (
        DEFAULT_SETTINGS,
        MOVING_AIR_SETTINGS,
        ControllerSettings,
    )

    moving = node_parameters(RunOptions(controller='moving-air'), _field())['controller']
    assert moving['energy_pitch_fraction'] == MOVING_AIR_SETTINGS.energy_pitch_fraction > 0
    assert 'gain_roll' not in moving  # unchanged fields stay graph.yaml's
    assert 'energy_pitch_fraction' not in node_parameters(RunOptions(), _field())['controller']
    # the twin of --compare-harness flies what the controller node reads
    for options, expected in ((RunOptions(controller='moving-air'), MOVING_AIR_SETTINGS),
                              (RunOptions(), DEFAULT_SETTINGS)):
        parameters = effective_parameters(node_parameters(options, _field()))
        assert _settings(ControllerSettings, parameters['controller']) == expected
    late = RunOptions(controller='moving-air', overrides=('controller.blend_high=4.0',))
    assert node_parameters(late, _field())['controller']['blend_high'] == 4.0
    assert RunOptions(controller='moving-air').describe()['controller'] == 'moving-air'
    with pytest.raises(RunError, match='--controller must be one of default, moving-air'):
        RunOptions(controller='gusty')


@pytest.mark.parametrize(('override', 'message'), [
    ('fdm.clock_period=fast', 'expected an integer'),
    ('fdm.rate=50.0', "no 'rate' for mi_fdm"),
    ('autopilot.gain=1', "unknown node 'autopilot'"),
    ('clock_period=1', 'expected node.param=value'),
])
def test_bad_set_overrides_are_refused_as_by_mi_launch(override, message):
    with pytest.raises(LaunchError, match=message):
        RunOptions(overrides=(override,))


def test_a_start_inside_a_bumper_is_refused_naming_the_obstacle():
    bumper = RunOptions().flight_profile().replanner.bumper
    assert bumper == 10.0
    near = Circle(7, 30.0, 0.0, 30.0 - bumper + 0.5)  # 9.5 m of clearance
    wall = Segment(4, -5.0, 8.0, 5.0, 8.0)            # 8 m beside the start
    far = Circle(2, 200.0, 0.0, 30.0)
    with pytest.raises(RunError, match=r'within the 10 m bumper of segment 4 \(8\.0 m away\), '
                                       r'circle 7 \(9\.5 m away\)'):
        check_start(RunOptions(), _field(near, wall, far))
    check_start(RunOptions(), _field(Circle(7, 30.0, 0.0, 19.5), far))  # 10.5 m: clear
    check_start(RunOptions(), _field())
    # a bumper or a start set for the run counts
    with pytest.raises(RunError, match='circle 7'):
        check_start(RunOptions(overrides=('planner.bumper=11.0',)),
                    _field(Circle(7, 30.0, 0.0, 19.5)))
    check_start(RunOptions(overrides=('fdm.initial_east=-40.0',)), _field(near, far))


def test_mi_run_refuses_a_bad_field_in_one_line_before_starting(tmp_path):
    path = tmp_path / 'blocked.yaml'
    path.write_text(dump_field(_field(Circle(3, 12.0, 0.0, 5.0))))
    done = _mi('run', '--field', str(path), '--bags-dir', str(tmp_path / 'bags'))
    assert done.returncode == 2, done
    assert done.stderr.strip().splitlines() == [
        'mi: error: the start (0, 0) m is within the 10 m bumper of circle 3 (7.0 m away): '
        'the planner cannot plan from there']
    assert not (tmp_path / 'bags').exists()  # nothing started, no run directory
    done = _mi('run', '--field-seed', '-3', '--bags-dir', str(tmp_path / 'bags'))
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == ['mi: error: --field-seed must be >= 0, got -3']
    done = _mi('run', '--set', 'fdm.clock_period=fast', '--bags-dir', str(tmp_path / 'bags'))
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        'mi: error: --set fdm.clock_period=fast: expected an integer']
