"""FDM checkpoints (mi_fdm.checkpoint): a restored flight goes on bit for bit; bad files are
refused in one line naming the file."""

import hashlib
import json
from dataclasses import replace

import numpy as np
import pytest

from mi_common.fileio import FileExistsRefusedError
from mi_fdm.checkpoint import (
    CheckpointError,
    FdmCheckpoint,
    checkpoint_text,
    load_checkpoint,
    pending_path,
    save_checkpoint,
)
from mi_fdm.params import DRIFT, params_hash
from mi_fdm.simulator import Simulator
from mi_fdm.trim import trim

IDENTITY = {'fdm_hash': params_hash(DRIFT), 'rate_hz': 100.0, 'initial_airspeed': 22.0}


def _commands(n: int, controls: np.ndarray) -> np.ndarray:
    """A wiggling command sequence (elevator and aileron doublets on the trim)."""
    t = np.arange(n) * 0.01
    commands = np.tile(controls, (n, 1))
    commands[:, 0] += 0.05 * np.sin(2.0 * t)
    commands[:, 1] += 0.08 * np.sign(np.sin(1.3 * t))
    return commands


def _checkpoint(sim: Simulator, command: np.ndarray) -> FdmCheckpoint:
    return FdmCheckpoint(identity=IDENTITY, step=sim.step_index, state=sim.state,
                         controls=sim.controls, clamped_count=sim.clamped_count,
                         command=command, any_command=True,
                         last_command_step=sim.step_index - 1, last_command_ns=-1,
                         commanded_step=sim.step_index - 1, phase='commanded',
                         counters={'commands_received': 7})


def test_a_restored_flight_goes_on_bit_for_bit(tmp_path):
    start = trim(22.0)
    commands = _commands(400, start.controls)
    straight = Simulator()
    straight.reset(start.state, start.controls)
    for command in commands:
        straight.step(command)

    first = Simulator()
    first.reset(start.state, start.controls)
    for command in commands[:173]:
        first.step(command)
    path = tmp_path / 'fdm.checkpoint'
    save_checkpoint(path, _checkpoint(first, commands[172]))
    restored = load_checkpoint(path, IDENTITY)
    assert restored.step == 173 and restored.counters['commands_received'] == 7
    assert np.array_equal(restored.command, commands[172])
    second = Simulator()
    second.restore(restored.state, restored.controls, restored.step, restored.clamped_count)
    assert second.time == first.time
    for command in commands[173:]:
        second.step(command)
    assert second.step_index == straight.step_index == 400
    assert np.array_equal(second.state, straight.state)  # every bit
    assert np.array_equal(second.controls, straight.controls)


@pytest.fixture
def good(tmp_path):
    sim = Simulator()
    start = trim(22.0)
    sim.reset(start.state, start.controls)
    sim.step(start.controls)
    path = tmp_path / 'good.checkpoint'
    save_checkpoint(path, _checkpoint(sim, start.controls))
    return path


def test_an_existing_checkpoint_is_not_overwritten_unless_asked(good):
    before = good.read_text()
    checkpoint = load_checkpoint(good, IDENTITY)
    with pytest.raises(FileExistsRefusedError):
        save_checkpoint(good, replace(checkpoint, step=5, last_command_step=4))
    assert good.read_text() == before
    save_checkpoint(good, replace(checkpoint, step=5, last_command_step=4), overwrite=True)
    assert load_checkpoint(good, IDENTITY).step == 5


def _spoil(good, tmp_path, how: str):
    text = good.read_text()
    top = json.loads(text)
    path = tmp_path / f'{how}.checkpoint'
    if how == 'truncated':
        path.write_text(text[:len(text) // 2])
    elif how == 'empty':
        path.write_text('')
    elif how == 'flipped':  # one digit of the state changed: still JSON, checksum fails
        top['body']['state'][3] += 1e-9
        path.write_text(json.dumps(top))
    elif how == 'other_format':
        top['format'] = 'mi-primitive-library'
        path.write_text(json.dumps(top))
    elif how == 'newer_version':
        top['format_version'] = 99
        path.write_text(json.dumps(top))
    elif how == 'short_state':  # a consistent checksum over wrong contents
        top['body']['state'] = top['body']['state'][:12]
        canonical = json.dumps(top['body'], sort_keys=True, separators=(',', ':'))
        top['sha256'] = hashlib.sha256(canonical.encode()).hexdigest()
        path.write_text(json.dumps(top))
    return path


@pytest.mark.parametrize(('how', 'says'), [
    ('truncated', 'truncated or corrupt'),
    ('empty', 'truncated or corrupt'),
    ('flipped', 'checksum mismatch'),
    ('other_format', 'not an FDM checkpoint'),
    ('newer_version', 'format version 99'),
    ('short_state', 'inconsistent FDM checkpoint'),
])
def test_bad_checkpoints_are_refused_in_one_line(good, tmp_path, how, says):
    path = _spoil(good, tmp_path, how)
    with pytest.raises(CheckpointError) as error:
        load_checkpoint(path, IDENTITY)
    text = str(error.value)
    assert says in text and str(path) in text and '\n' not in text


def test_a_checkpoint_of_another_flight_is_refused(good):
    with pytest.raises(CheckpointError, match='other FDM parameters'):
        load_checkpoint(good, {**IDENTITY, 'fdm_hash': params_hash(replace(DRIFT, mass=0.3))})
    with pytest.raises(CheckpointError, match=r'rate_hz 100.0 there, 50.0 here'):
        load_checkpoint(good, {**IDENTITY, 'rate_hz': 50.0})
    with pytest.raises(CheckpointError, match='no such FDM checkpoint'):
        load_checkpoint(good.with_name('missing'), IDENTITY)


def test_a_crash_in_the_middle_of_a_write_leaves_a_whole_checkpoint(good):
    checkpoint = load_checkpoint(good, IDENTITY)
    pending = pending_path(good)
    newer = replace(checkpoint, step=9, last_command_step=8)
    # killed while writing the new contents: the old checkpoint is read
    pending.write_text(checkpoint_text(newer)[:40])
    assert load_checkpoint(good, IDENTITY).step == checkpoint.step
    # killed between removing the old one and moving the new one in: the new one is read
    pending.write_text(checkpoint_text(newer))
    good.unlink()
    assert load_checkpoint(good, IDENTITY).step == 9
    with pytest.raises(FileExistsRefusedError):  # a new flight does not take it over either
        save_checkpoint(good, checkpoint)
    # the next write finishes the move before it writes: a whole checkpoint all along
    save_checkpoint(good, replace(checkpoint, step=10, last_command_step=9), overwrite=True)
    assert load_checkpoint(good, IDENTITY).step == 10 and not pending.exists()
