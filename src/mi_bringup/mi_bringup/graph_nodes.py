"""The one table of the graph's nodes, and where their executables and parameter file live.

Both the project launcher (`mi launch`, `mi_bringup.launcher`) and the ROS 2 launch file
(`launch/graph.launch.py`, checked against this table by tests/test_launch_file.py) start these
nodes with `config/graph.yaml`, whose sections are keyed by the node names below.
"""

from __future__ import annotations

import os
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from mi_common.errors import MiError

PACKAGE = 'mi_bringup'
PARAMS_FILE = 'graph.yaml'  # in share/mi_bringup/config (installed) or src/mi_bringup/config


class LaunchError(MiError):
    """A graph that cannot be started as asked: unknown node, missing executable, bad override."""


@dataclass(frozen=True)
class GraphNode:
    """One node of the graph: short key of the command line, ROS node name, package, executable."""

    key: str         # as in `mi launch --nodes fdm,sensor` and `--set fdm.rate_hz=50.0`
    name: str        # ROS node name (the section of graph.yaml; the launcher remaps to it)
    package: str
    executable: str  # console script, installed into lib/<package>/
    respawn: bool = True         # started again after an early exit (`--on-exit respawn`;
    respawn_delay: float = 1.0   # [s] wall; launch_ros's respawn / respawn_delay)


# Start order: the clock source first, the consumers of its state after it. Every node may be
# respawned: each restarts where the flight is (docs/reliability.md); the FDM continues its
# flight only with a checkpoint and resume:=true (`mi run` gives it both).
GRAPH_NODES = (
    GraphNode('fdm', 'mi_fdm', 'mi_fdm', 'mi_fdm_node', respawn_delay=0.5),
    GraphNode('sensor', 'mi_sensor_node', 'mi_sensor', 'mi_sensor_node'),
    GraphNode('planner', 'mi_planner', 'mi_planner', 'mi_planner_node'),
    GraphNode('controller', 'mi_controller', 'mi_controller', 'mi_controller_node'),
)


def graph_node(key: str) -> GraphNode:
    """The table entry of `key` (LaunchError naming the known keys otherwise)."""
    for node in GRAPH_NODES:
        if node.key == key:
            return node
    known = ', '.join(n.key for n in GRAPH_NODES)
    raise LaunchError(f'unknown node {key!r}; the graph has: {known}')


def _ament_prefix(package: str) -> Path | None:
    """Install prefix of `package` from the ament index, if the environment has one."""
    if not os.environ.get('AMENT_PREFIX_PATH'):
        return None
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        return Path(get_package_prefix(package))
    except PackageNotFoundError:
        return None


def default_params_file() -> Path:
    """graph.yaml: the installed share/mi_bringup/config copy, else the source tree's."""
    candidates = [Path(__file__).resolve().parents[1] / 'config' / PARAMS_FILE]
    prefix = _ament_prefix(PACKAGE)
    if prefix is not None:
        candidates.insert(0, prefix / 'share' / PACKAGE / 'config' / PARAMS_FILE)
    for path in candidates:
        if path.is_file():
            return path
    raise LaunchError(f'{PARAMS_FILE} not found (looked at {", ".join(map(str, candidates))})')


def find_executable(node: GraphNode) -> Path:
    """The node's executable: lib/<package>/ of its ament prefix or of this Python's prefix,
    else the PATH."""
    prefixes = [p for p in (_ament_prefix(node.package), Path(sys.prefix)) if p is not None]
    for prefix in prefixes:
        path = prefix / 'lib' / node.package / node.executable
        if os.access(path, os.X_OK):
            return path
    found = shutil.which(node.executable)
    if found:
        return Path(found)
    raise LaunchError(f'executable {node.executable} of node {node.key!r} not found in '
                      f'lib/{node.package} or on PATH (is package {node.package} installed? '
                      f'run `make setup`)')
