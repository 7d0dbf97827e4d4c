"""Every package.xml names what its package uses, and no package uses one above its floor.

For each ament_python package under src/, the imports of its Python files are read with `ast`
(module-level and function-level, `import x` and `from x import y`), plus the two ways the code
reaches a package by name: a dotted module string (`'mi_lab.library_commands'`, which
`mi_bringup.cli` hands to importlib) and the package of a node it starts (`Node(package=...)`
in a launch file, `GraphNode(key, name, package, executable)`). Each is mapped to the ROS
package or rosdep key it comes from (the tables below); the package's `<exec_depend>`s must
name all of them, and, for the workspace's own packages, nothing else (no stale workspace
dependency). An import that is in neither table fails the test: decide where it belongs.
"""

import ast
import re
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / 'src'

# The ament_python packages, ground floor first.
PACKAGES = ('mi_common', 'mi_fdm', 'mi_controller', 'mi_sensor', 'mi_planner', 'mi_lab',
            'mi_bringup')
WORKSPACE = frozenset(PACKAGES) | {'mi_interfaces'}

# ROS packages imported under their own name (client library, launch, messages).
ROS = frozenset({
    'rclpy', 'launch', 'launch_ros', 'ament_index_python', 'rcl_interfaces', 'std_msgs',
    'geometry_msgs', 'nav_msgs', 'visualization_msgs', 'rosgraph_msgs', 'builtin_interfaces',
    'tf2_msgs', 'sensor_msgs'})

# Third-party Python modules -> their rosdep key.
ROSDEP = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'matplotlib': 'python3-matplotlib',
    'yaml': 'python3-yaml',
    'numba': 'python3-numba',
    'tqdm': 'python3-tqdm',
    'dask': 'python3-dask',
    'distributed': 'python3-dask',  # dask's distributed scheduler
    'psutil': 'python3-psutil',
}

# Imported but not an exec_depend: build tooling, and pip-only modules of requirements.in
# that rosdep has no key for (each is imported lazily, by the one command that needs it).
NOT_A_DEPENDENCY = frozenset({
    'setuptools',  # setup.py
    'casadi',      # trajectory optimisation of the agile library (mi_lab, mi_fdm.symbolic_model)
    'jsbsim',      # cross-check of the flight model (mi_fdm.jsbsim_backend)
    'rosbags',     # bag reading and writing (mi_bringup.bag_io)
    'mcap', 'mcap_ros2',
})

# Which workspace packages each package may use: a floor uses only the floors below it.
FLOORS = {
    'mi_common': {'mi_interfaces'},
    'mi_fdm': {'mi_common', 'mi_interfaces'},
    'mi_controller': {'mi_common', 'mi_fdm', 'mi_interfaces'},
    'mi_sensor': {'mi_common', 'mi_interfaces'},
    'mi_planner': {'mi_common', 'mi_fdm', 'mi_sensor', 'mi_interfaces'},
    'mi_lab': {'mi_common', 'mi_fdm', 'mi_controller', 'mi_sensor', 'mi_planner',
               'mi_interfaces'},
    # the top floor: the `mi` executable mounts every package's commands, the lab's too
    'mi_bringup': {'mi_common', 'mi_fdm', 'mi_controller', 'mi_sensor', 'mi_planner',
                   'mi_lab', 'mi_interfaces'},
}

MODULE_STRING = re.compile(r'(mi_[a-z]+)(\.[a-z_][a-z0-9_]*)+')


def python_files(package: str) -> list[Path]:
    root = SRC / package
    return sorted(p for p in root.rglob('*.py')
                  if not {'test', 'build', 'install'} & set(p.relative_to(root).parts)
                  and '.egg-info' not in str(p))


def uses(package: str) -> dict[str, list[str]]:
    """Top-level names the package's code reaches -> where ('file:line'), stdlib and the
    package itself excluded."""
    found: dict[str, list[str]] = {}

    def add(name: str, path: Path, node: ast.AST) -> None:
        top = name.split('.')[0]
        if top != package and top not in sys.stdlib_module_names:
            found.setdefault(top, []).append(
                f'{path.relative_to(SRC / package)}:{node.lineno}')

    for path in python_files(package):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    add(alias.name, path, node)
            elif isinstance(node, ast.ImportFrom):
                if node.level == 0 and node.module:
                    add(node.module, path, node)
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                match = MODULE_STRING.fullmatch(node.value)
                if match and match.group(1) in WORKSPACE and module_exists(node.value):
                    add(node.value, path, node)
            elif isinstance(node, ast.Call):
                for started in launched_package(node):
                    add(started, path, node)
    return found


def module_exists(dotted: str) -> bool:
    top, *rest = dotted.split('.')
    base = SRC / top / top / Path(*rest) if rest else SRC / top / top
    return base.with_suffix('.py').is_file() or (base / '__init__.py').is_file()


def launched_package(call: ast.Call) -> list[str]:
    """The workspace package whose node this call starts, if it is one."""
    name = getattr(call.func, 'id', getattr(call.func, 'attr', None))
    values = [k.value for k in call.keywords if k.arg == 'package']
    if name == 'GraphNode' and len(call.args) >= 3:
        values.append(call.args[2])
    return [v.value for v in values
            if isinstance(v, ast.Constant) and v.value in WORKSPACE]


def exec_depends(package: str) -> set[str]:
    root = ElementTree.parse(SRC / package / 'package.xml').getroot()
    assert root.findtext('name') == package
    return {e.text.strip() for tag in ('exec_depend', 'depend') for e in root.iter(tag)}


def dependency_of(module: str) -> str | None:
    if module in WORKSPACE or module in ROS:
        return module
    if module in ROSDEP:
        return ROSDEP[module]
    if module in NOT_A_DEPENDENCY:
        return None
    raise AssertionError(f'no mapping for the import {module!r}: add it to ROS, ROSDEP or '
                         'NOT_A_DEPENDENCY in this test')


def required(package: str) -> dict[str, list[str]]:
    """exec_depend -> where the code needs it."""
    needed: dict[str, list[str]] = {}
    for module, where in uses(package).items():
        dependency = dependency_of(module)
        if dependency is not None:
            needed.setdefault(dependency, []).extend(where)
    return needed


def test_the_package_list_is_every_ament_python_package():
    found = {p.parent.name for p in SRC.glob('*/setup.py')}
    assert found == set(PACKAGES)


def test_the_scan_sees_function_level_and_by_name_imports():
    # lazy imports inside handlers, importlib module names and launched nodes all count
    assert 'mi_common/fileio.py' in ' '.join(uses('mi_common')['matplotlib'])
    assert 'mi_lab' in uses('mi_bringup') and 'mi_fdm' in uses('mi_bringup')


@pytest.mark.parametrize('package', PACKAGES)
def test_exec_depends_name_every_import(package):
    declared = exec_depends(package)
    missing = {d: where[:3] for d, where in required(package).items() if d not in declared}
    assert not missing, f'{package}/package.xml lacks exec_depends (used at): {missing}'


@pytest.mark.parametrize('package', PACKAGES)
def test_no_stale_workspace_dependency(package):
    stale = (exec_depends(package) & WORKSPACE) - set(required(package))
    assert not stale, f'{package}/package.xml names {sorted(stale)}, which it does not use'


@pytest.mark.parametrize('package', PACKAGES)
def test_no_package_uses_one_above_its_floor(package):
    above = {d: where for d, where in required(package).items()
             if d in WORKSPACE and d not in FLOORS[package]}
    assert not above, f'{package} uses packages above its floor: {above}'
