"""The Maneuver Interruption graph for a full ROS 2 install (Jazzy or Kilted).

    ros2 launch mi_bringup graph.launch.py
    ros2 launch mi_bringup graph.launch.py planner:=false controller:=false
    ros2 launch mi_bringup graph.launch.py params_file:=/path/to/my_graph.yaml

Starts the nodes of mi_bringup/graph_nodes.py (the same table `mi launch` uses in the pip
environment; tests/test_launch_file.py checks that the two agree) with config/graph.yaml.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _node(key: str, name: str, package: str, executable: str) -> Node:
    return Node(package=package, executable=executable, name=name,
                parameters=[LaunchConfiguration('params_file')], output='screen',
                emulate_tty=True, condition=IfCondition(LaunchConfiguration(key)))


def generate_launch_description() -> LaunchDescription:
    params_file = os.path.join(get_package_share_directory('mi_bringup'), 'config', 'graph.yaml')
    nodes = [
        _node('fdm', name='mi_fdm', package='mi_fdm', executable='mi_fdm_node'),
        _node('sensor', name='mi_sensor_node', package='mi_sensor', executable='mi_sensor_node'),
        _node('planner', name='mi_planner', package='mi_planner', executable='mi_planner_node'),
        _node('controller', name='mi_controller', package='mi_controller',
              executable='mi_controller_node'),
    ]
    arguments = [DeclareLaunchArgument('params_file', default_value=params_file,
                                       description='parameter YAML of the four nodes')]
    arguments += [DeclareLaunchArgument(key, default_value='true',
                                        description=f'start the {key} node')
                  for key in ('fdm', 'sensor', 'planner', 'controller')]
    return LaunchDescription(arguments + nodes)
