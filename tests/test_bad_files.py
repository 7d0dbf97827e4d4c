"""Corrupt, truncated and mismatched files: one line of error and a non-zero exit, both from the
`mi` commands and at node start-up (README "Reliability")."""

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from mi_bringup.bag_io import BagWriter
from mi_fdm.checkpoint import FdmCheckpoint, save_checkpoint
from mi_fdm.fdm_node import FdmNodeSettings, flight_identity
from mi_interfaces.msg import LockstepAck
from mi_planner.library import DEFAULT_LIBRARY, load_library, save_library
from mi_sensor.field import field_from_seed, save_field


def _truncated(source: Path, target: Path) -> Path:
    data = source.read_bytes()
    target.write_bytes(data[:len(data) // 2])
    return target


@pytest.fixture(scope='module')
def files(tmp_path_factory) -> dict[str, Path]:
    """Bad files of every kind, and a library that does not match the default connections."""
    tmp = tmp_path_factory.mktemp('bad_files')
    library = load_library(Path(DEFAULT_LIBRARY))
    first = library.trims[0]
    other = replace(library, trims=(replace(first, controls=first.controls + 1e-6),)
                    + library.trims[1:])
    save_library(tmp / 'other_library.npz', other)
    save_field(field_from_seed(3), tmp / 'field.yaml')
    field_text = (tmp / 'field.yaml').read_text()
    (tmp / 'field_truncated.yaml').write_text(field_text[:len(field_text) // 2])
    (tmp / 'garbage.yaml').write_text('obstacles: [1, 2\n')
    with BagWriter(tmp / 'bag') as bag:
        bag.add_topic('/lockstep/ack', 'mi_interfaces/msg/LockstepAck')
        for step in range(200):
            bag.write('/lockstep/ack', step, serialize_message(LockstepAck(step=step)))
    mcap = next((tmp / 'bag').glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[:len(mcap.read_bytes()) // 2])
    (tmp / 'noise.npz').write_bytes(b'PK\x03\x04 not really a zip file')
    checkpoint = FdmCheckpoint(
        identity=flight_identity(FdmNodeSettings()), step=100,
        state=np.r_[0.0, 0.0, -100.0, 22.0, 0.0, 0.0, 1.0, np.zeros(6)], controls=np.zeros(4),
        clamped_count=0, command=np.zeros(4), any_command=True, last_command_step=99,
        last_command_ns=-1, commanded_step=99, phase='commanded')
    save_checkpoint(tmp / 'fdm.checkpoint', checkpoint)
    save_checkpoint(tmp / 'fdm_50hz.checkpoint', replace(
        checkpoint, identity=flight_identity(FdmNodeSettings(rate_hz=50.0))))
    return {
        'checkpoint': tmp / 'fdm.checkpoint',
        'checkpoint_truncated': _truncated(tmp / 'fdm.checkpoint',
                                           tmp / 'fdm_truncated.checkpoint'),
        'checkpoint_50hz': tmp / 'fdm_50hz.checkpoint',
        'library_truncated': _truncated(Path(DEFAULT_LIBRARY), tmp / 'library_truncated.npz'),
        'noise': tmp / 'noise.npz',
        'other_library': tmp / 'other_library.npz',
        'field_truncated': tmp / 'field_truncated.yaml',
        'garbage': tmp / 'garbage.yaml',
        'bag': tmp / 'bag',
    }


def _mi(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'mi_bringup.cli', *args], capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize(('command', 'file'), [
    (('library', 'info'), 'library_truncated'),
    (('library', 'info'), 'noise'),
    (('connections', 'info'), 'library_truncated'),
    (('connections', 'info'), 'noise'),
    (('field', 'check'), 'field_truncated'),
    (('field', 'check'), 'garbage'),
    (('bag', 'info'), 'bag'),
])
def test_mi_commands_refuse_bad_files_in_one_line(files, command, file):
    result = _mi(*command, str(files[file]))
    assert result.returncode != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in result.stderr, result.stderr
    assert str(files[file].name) in lines[0]


def test_mismatched_connections_are_refused(files):
    from mi_planner.library import DEFAULT_CONNECTIONS

    result = _mi('connections', 'info', '--library', str(files['other_library']),
                 str(DEFAULT_CONNECTIONS))
    assert result.returncode != 0
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert 'library' in result.stderr


@pytest.mark.graph
def test_nodes_refuse_bad_files_at_start_up_in_one_line(graph, files):
    before = files['checkpoint'].read_bytes()
    resume = ('-p', 'resume:=true')
    starts = {
        'planner_truncated': ('mi_planner.planner_node', 'library_file', 'library_truncated'),
        'planner_mismatch': ('mi_planner.planner_node', 'library_file', 'other_library'),
        'sensor_truncated': ('mi_sensor.sensor_node', 'field_file', 'field_truncated'),
        'sensor_garbage': ('mi_sensor.sensor_node', 'field_file', 'garbage'),
        'controller_truncated': ('mi_controller.controller_node', 'library_file',
                                 'library_truncated'),
        'fdm_truncated': ('mi_fdm.fdm_node', 'checkpoint', 'checkpoint_truncated', *resume),
        'fdm_mismatch': ('mi_fdm.fdm_node', 'checkpoint', 'checkpoint_50hz', *resume),
        'fdm_not_asked': ('mi_fdm.fdm_node', 'checkpoint', 'checkpoint'),  # not to overwrite
    }
    processes = {name: graph.start(graph.module(module, '--ros-args', '-p',
                                                f'{param}:={files[file]}', *more), name)
                 for name, (module, param, file, *more) in starts.items()}
    for process in processes.values():
        assert process.wait(60) == 1, process.describe()
        errors = [line for line in process.stderr().splitlines() if '[ERROR]' in line]
        assert len(errors) == 1 and 'cannot start' in errors[0], process.describe()
        assert 'Traceback' not in process.stderr()
    assert 'built for primitive library' in processes['planner_mismatch'].stderr()
    assert 'truncated or corrupt' in processes['fdm_truncated'].stderr()
    assert 'rate_hz 50.0 there, 100.0 here' in processes['fdm_mismatch'].stderr()
    assert 'exists: set resume:=true' in processes['fdm_not_asked'].stderr()
    assert files['checkpoint'].read_bytes() == before
