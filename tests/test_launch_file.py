"""graph.launch.py and graph.yaml agree with the node table the project launcher uses.

launch_ros is not installed here, so the launch file is parsed, not run: its Node actions must
name the table's (name, package, executable) in order and pass the installed graph.yaml.
graph.yaml must hold every parameter the FDM and sensor nodes declare, at their defaults: read
from the nodes themselves, started without any parameter file.
"""

import ast
import dataclasses
from pathlib import Path

import pytest
import yaml

from mi_bringup.graph_nodes import GRAPH_NODES, PARAMS_FILE, default_params_file, graph_node
from mi_bringup.launcher import MAX_RESPAWNS, node_parameters
from mi_common.fileio import package_path
from mi_controller.controller import DEFAULT_SETTINGS
from mi_controller.controller_node import ControllerNodeSettings
from mi_fdm.fdm_node import FdmNodeSettings
from mi_planner.library import DEFAULT_LIBRARY
from mi_planner.planner_node import PlannerNodeSettings
from mi_planner.profile import REPORTED
from mi_sensor.field import FieldSettings
from mi_sensor.sensor import SensorSettings
from mi_sensor.sensor_node import SensorNodeSettings

BRINGUP = Path(__file__).resolve().parents[1] / 'src' / 'mi_bringup'
LAUNCH_FILE = BRINGUP / 'launch' / 'graph.launch.py'


def _keywords(call: ast.Call) -> dict[str, object]:
    return {k.arg: k.value.value for k in call.keywords if isinstance(k.value, ast.Constant)}


def test_launch_file_starts_the_table_nodes_with_graph_yaml():
    tree = ast.parse(LAUNCH_FILE.read_text(), filename=str(LAUNCH_FILE))
    compile(tree, str(LAUNCH_FILE), 'exec')
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)]
    helper = next(f for f in tree.body if isinstance(f, ast.FunctionDef) and f.name == '_node')
    node_actions = [c for c in ast.walk(helper) if isinstance(c, ast.Call)
                    and isinstance(c.func, ast.Name) and c.func.id == 'Node']
    assert len(node_actions) == 1
    passed = {k.arg for k in node_actions[0].keywords}
    assert {'package', 'executable', 'name', 'parameters'} <= passed
    started = [(c.args[0].value, _keywords(c)) for c in calls
               if isinstance(c.func, ast.Name) and c.func.id == '_node']
    assert [(key, kw['name'], kw['package'], kw['executable']) for key, kw in started] == [
        (n.key, n.name, n.package, n.executable) for n in GRAPH_NODES]
    # respawn as the project launcher's --on-exit respawn: the table's delays, the same limit
    assert {'respawn', 'respawn_delay', 'respawn_max_retries'} <= passed
    assert [kw['respawn_delay'] for _, kw in started] == [n.respawn_delay for n in GRAPH_NODES]
    assert all(n.respawn for n in GRAPH_NODES)
    limits = [n.value.value for n in ast.walk(tree) if isinstance(n, ast.Assign)
              and [t.id for t in n.targets] == ['MAX_RESPAWNS']]
    assert limits == [MAX_RESPAWNS]
    joins = [[a.value for a in c.args if isinstance(a, ast.Constant)] for c in calls
             if isinstance(c.func, ast.Attribute) and c.func.attr == 'join']
    assert ['config', PARAMS_FILE] in joins
    shares = [c.args[0].value for c in calls if isinstance(c.func, ast.Name)
              and c.func.id == 'get_package_share_directory']
    assert shares == ['mi_bringup']


def test_setup_installs_the_launch_file_and_the_yaml():
    setup = (BRINGUP / 'setup.py').read_text()
    assert "(f'share/{PACKAGE}/launch', glob('launch/*.launch.py'))" in setup
    assert "(f'share/{PACKAGE}/config', glob('config/*'))" in setup
    assert default_params_file() == BRINGUP / 'config' / PARAMS_FILE


def _yaml_section(key: str) -> dict:
    params = yaml.safe_load(default_params_file().read_text())
    assert [n for n in params] == [n.name for n in GRAPH_NODES]
    return node_parameters(params, graph_node(key).name)


def _defaults(settings: object) -> dict:
    """Settings fields as a YAML file holds them (tuples are string arrays: lists)."""
    return {k: list(v) if isinstance(v, tuple) else v
            for k, v in dataclasses.asdict(settings).items()}


def test_graph_yaml_holds_the_settings_defaults():
    fdm = _yaml_section('fdm')
    assert fdm.pop('use_sim_time') is False  # the clock source runs on wall time
    defaults = _defaults(FdmNodeSettings())
    assert set(fdm) == set(defaults), f'graph.yaml lacks {set(defaults) - set(fdm)}, ' \
                                      f'has extra {set(fdm) - set(defaults)}'
    for name, value in defaults.items():
        assert fdm[name] == value and type(fdm[name]) is type(value), name
    sensor = _yaml_section('sensor')
    assert sensor.pop('use_sim_time') is True
    defaults = {}
    for settings in (SensorNodeSettings(), SensorSettings(), FieldSettings()):
        defaults.update(_defaults(settings))
    assert set(sensor) == set(defaults), f'graph.yaml lacks {set(defaults) - set(sensor)}, ' \
                                         f'has extra {set(sensor) - set(defaults)}'
    for name, value in defaults.items():
        assert sensor[name] == value and type(sensor[name]) is type(value), name
    # the planner flies the reported profile; wall-clock budgets unless a run sets a tick
    planner = _yaml_section('planner')
    assert planner.pop('use_sim_time') is True
    assert planner.pop('clock_tick') == 0.0
    expected = {**_defaults(PlannerNodeSettings()), **_defaults(REPORTED.replanner),
                **_defaults(REPORTED.search), 'step_period': REPORTED.decision_period}
    expected.pop('clock_tick')
    expected['library_file'] = 'package://mi_planner/data/library.npz'
    assert set(planner) == set(expected), f'graph.yaml lacks {set(expected) - set(planner)}, ' \
                                          f'has extra {set(planner) - set(expected)}'
    for name, value in expected.items():
        assert planner[name] == value and type(planner[name]) is type(value), name
    # the controller checks plans against the library the planner flies (the committed one)
    section = _yaml_section('controller')
    assert section.pop('use_sim_time') is True
    expected = {**_defaults(ControllerNodeSettings()), **_defaults(DEFAULT_SETTINGS),
                'library_file': planner['library_file']}
    assert set(section) == set(expected), f'graph.yaml lacks {set(expected) - set(section)}, ' \
                                          f'has extra {set(section) - set(expected)}'
    for name, value in expected.items():
        assert section[name] == value and type(section[name]) is type(value), name
    assert package_path(section['library_file']) == DEFAULT_LIBRARY


def _declared_parameters(graph, node_name: str) -> dict:
    """name -> value of every parameter the node declares (None where the node's parameter
    service returns no value, as rclpy does for an empty string array)."""
    from rclpy.parameter import parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(graph.node, node_name)
    graph.spin_until(lambda: client.services_are_ready(), 20, f'parameter services of {node_name}')
    listed = client.list_parameters()
    graph.spin_until(listed.done, 10, f'list_parameters of {node_name}')
    declared = {}
    for name in listed.result().result.names:
        value = client.get_parameters([name])
        graph.spin_until(value.done, 10, f'parameter {name} of {node_name}')
        values = value.result().values
        declared[name] = parameter_value_to_python(values[0]) if values else None
    return declared


@pytest.mark.graph
def test_graph_yaml_names_every_parameter_the_nodes_declare(graph):
    # Started as `ros2 run` would: no parameter file, no remapping: the nodes' own names are the
    # table's, so graph.yaml applies to them under either launcher.
    for key in ('fdm', 'sensor'):
        graph.start(graph.module(f'{graph_node(key).package}.{key}_node'), key)
    for key in ('fdm', 'sensor'):
        declared = _declared_parameters(graph, graph_node(key).name)
        declared.pop('start_type_description_service', None)  # rclpy's own, not the node's
        section = _yaml_section(key)
        assert set(declared) == set(section), (
            f'{key}: graph.yaml lacks {set(declared) - set(section)}, '
            f'has extra {set(section) - set(declared)}')
        for name, value in declared.items():
            if name != 'use_sim_time' and value is not None:
                assert section[name] == value, f'{key}.{name}'
