"""The workspace builds with plain `colcon build`, as on a full ROS 2 install.

The pip environment's prefix (.venv) stands in for /opt/ros/<distro>: the same sources, the
same CMakeLists (its include-directory workaround must be harmless), the same setup.py files.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PREFIX = Path(sys.prefix)


@pytest.mark.slow
def test_colcon_build_then_source_install_gives_messages_and_executables(tmp_path):
    colcon = PREFIX / 'bin' / 'colcon'
    if not colcon.exists():
        pytest.fail(f'colcon is missing from {PREFIX}: run `make setup`')
    shutil.copytree(ROOT / 'src', tmp_path / 'src',
                    ignore=shutil.ignore_patterns('__pycache__', '*.egg-info'))
    env = dict(os.environ, AMENT_PREFIX_PATH=str(PREFIX), CMAKE_PREFIX_PATH=str(PREFIX))
    build = subprocess.run([str(colcon), 'build', '--event-handlers', 'console_direct-'],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    assert (tmp_path / 'install' / 'mi_bringup' / 'lib' / 'mi_bringup' / 'mi').exists(), \
        'console scripts must land in lib/<package> where `ros2 run` looks'
    probe = ('import mi_interfaces.msg as m, mi_fdm; '
             'assert "install" in m.__file__, m.__file__; print(m.MotionPlan().plan_id)')
    run = subprocess.run(
        ['bash', '-c', f'source install/setup.bash && {sys.executable} -c \'{probe}\''],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.stdout.strip() == '0'
