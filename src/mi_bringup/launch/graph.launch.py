"""The Maneuver Interruption graph for a full ROS 2 install (Jazzy or Kilted).

    ros2 launch mi_bringup graph.launch.py
    ros2 launch mi_bringup graph.launch.py planner:=false controller:=false
    ros2 launch mi_bringup graph.launch.py params_file:=/path/to/my_graph.yaml
    ros2 launch mi_bringup graph.launch.py respawn:=false

Starts the nodes of mi_bringup/graph_nodes.py (the same table `mi launch` uses in the pip
environment; tests/test_launch_file.py checks that the two agree) with config/graph.yaml.
A node that dies is started again after its respawn_delay (launch_ros `respawn`, as `mi launch
--on-exit respawn`); the FDM then continues its flight only if the parameter file gives it a
`checkpoint` file and `resume: true` (docs/reliability.md).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

MAX_RESPAWNS = 3  # per node, as mi_bringup.launcher.MAX_RESPAWNS


def _node(key: str, name: str, package: str, executable: str, respawn_delay: float) -> Node:
    return Node(package=package, executable=executable, name=name,
                parameters=[LaunchConfiguration('params_file')], output='screen',
                emulate_tty=True, condition=IfCondition(LaunchConfiguration(key)),
                respawn=LaunchConfiguration('respawn'), respawn_delay=respawn_delay,
                respawn_max_retries=MAX_RESPAWNS)


def generate_launch_description() -> LaunchDescription:
    params_file = os.path.join(get_package_share_directory('mi_bringup'), 'config', 'graph.yaml')
    nodes = [
        _node('fdm', name='mi_fdm', package='mi_fdm', executable='mi_fdm_node',
              respawn_delay=0.5),
        _node('sensor', name='mi_sensor_node', package='mi_sensor', executable='mi_sensor_node',
              respawn_delay=1.0),
        _node('planner', name='mi_planner', package='mi_planner', executable='mi_planner_node',
              respawn_delay=1.0),
        _node('controller', name='mi_controller', package='mi_controller',
              executable='mi_controller_node', respawn_delay=1.0),
    ]
    arguments = [DeclareLaunchArgument('params_file', default_value=params_file,
                                       description='parameter YAML of the four nodes'),
                 DeclareLaunchArgument('respawn', default_value='true',
                                       description='start a node that died again, at most '
                                                   f'{MAX_RESPAWNS} times (true/false)')]
    arguments += [DeclareLaunchArgument(key, default_value='true',
                                        description=f'start the {key} node')
                  for key in ('fdm', 'sensor', 'planner', 'controller')]
    return LaunchDescription(arguments + nodes)
