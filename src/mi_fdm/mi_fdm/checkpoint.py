"""FDM checkpoints: what a restarted FDM node needs to continue a flight bit-exactly.

A checkpoint holds the simulator (13-state, actual actuator positions, step index, clamped count),
the FDM node's command bookkeeping (the last accepted command and the step it was accepted at,
the failsafe phase, its counters) and the identity of the flight: the Drift parameter hash
(mi_fdm.params.params_hash) and the node settings that shape the motion (`identity` of the
caller, e.g. rate_hz, the start trim, the failsafe timing). `load_checkpoint` refuses a file of
another identity, naming the first difference.

File format: UTF-8 JSON, one object {"format": "mi-fdm-checkpoint", "format_version", "sha256",
"body"}, where sha256 is of the canonical JSON of body (sorted keys, no spaces). Floats are
written as Python's repr, which reads back to the same float64 bits. Written through
`save_checkpoint`: a crash at any moment leaves the previous checkpoint or the new one, never
half of one, and never none.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mi_common.fileio import FileExistsRefusedError
from mi_fdm.errors import FdmError

FORMAT_NAME = 'mi-fdm-checkpoint'
FORMAT_VERSION = 1
COUNTERS = ('commands_received', 'commands_rejected', 'commands_clamped', 'lockstep_timeouts')


class CheckpointError(FdmError):
    """An FDM checkpoint is missing, truncated, corrupt or of another flight."""


@dataclass(frozen=True)
class FdmCheckpoint:
    """The FDM node at the moment it publishes state `step` (module docstring).

    state (13,) [pn pe pd u v w e0 e1 e2 e3 p q r] NED/FRD; controls (4,) actual actuator
    positions and command (4,) the last accepted command [elevator aileron rudder throttle]
    (rad, rad, rad, 0..1); *_step are step indices, last_command_ns a stamp [ns].
    """

    identity: dict               # fdm_hash and the node settings of the flight
    step: int
    state: np.ndarray
    controls: np.ndarray
    clamped_count: int
    command: np.ndarray
    any_command: bool            # a command was ever accepted (the failsafe is armed)
    last_command_step: int       # step at which the latest command was accepted
    last_command_ns: int         # realtime pacing: stamp of the latest accepted command
    commanded_step: int          # lockstep: step the latest accepted command answers
    phase: str                   # mi_fdm.failsafe.FailsafePhase value
    counters: dict = field(default_factory=dict)  # COUNTERS -> count


def _canonical(body: dict) -> str:
    return json.dumps(body, sort_keys=True, separators=(',', ':'), allow_nan=False)


def checkpoint_text(checkpoint: FdmCheckpoint) -> str:
    """The file contents of a checkpoint (module docstring)."""
    c = checkpoint
    body = {
        'identity': c.identity, 'step': int(c.step),
        'state': [float(v) for v in c.state], 'controls': [float(v) for v in c.controls],
        'clamped_count': int(c.clamped_count), 'command': [float(v) for v in c.command],
        'any_command': bool(c.any_command), 'last_command_step': int(c.last_command_step),
        'last_command_ns': int(c.last_command_ns), 'commanded_step': int(c.commanded_step),
        'phase': str(c.phase), 'counters': {k: int(c.counters.get(k, 0)) for k in COUNTERS},
    }
    text = _canonical(body)
    return json.dumps({'format': FORMAT_NAME, 'format_version': FORMAT_VERSION,
                       'sha256': hashlib.sha256(text.encode()).hexdigest(), 'body': body},
                      separators=(',', ':'), allow_nan=False) + '\n'


def pending_path(path: Path) -> Path:
    """Where save_checkpoint writes a checkpoint before moving it into place."""
    return path.with_name(path.name + '.new')


def save_checkpoint(path: Path, checkpoint: FdmCheckpoint, overwrite: bool = False) -> None:
    """Write a checkpoint so that a crash at any moment leaves a whole one to resume from;
    refuses an existing checkpoint unless `overwrite`.

    The contents go to `<path>.new`, then `path` is unlinked and `<path>.new` renamed to it;
    load_checkpoint reads `<path>.new` while `path` is missing. The atomic rename over the old
    file of mi_common.fileio.atomic_write would make ext4 flush the new data first (0.3 to several
    ms; auto_da_alloc), too slow for a checkpoint of every step; this costs some 50 us. Like
    atomic_write without its fsync, it survives a crash of the process, not an OS crash.
    """
    path = Path(path)
    pending = pending_path(path)
    if not overwrite and (path.exists() or pending.exists()):
        raise FileExistsRefusedError(f'{path} exists; not overwritten')
    if pending.exists() and not path.exists():
        os.rename(pending, path)  # finish a move a crash cut short before writing over it
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(pending, 'wb') as f:
        f.write(checkpoint_text(checkpoint).encode())
    path.unlink(missing_ok=True)
    os.rename(pending, path)


def _floats(body: dict, name: str, size: int) -> np.ndarray:
    value = np.array(body[name], dtype=np.float64)
    if value.shape != (size,) or not np.all(np.isfinite(value)):
        raise ValueError(f'{name} is not {size} finite numbers')
    return value


def load_checkpoint(path: Path, identity: dict) -> FdmCheckpoint:
    """Read a checkpoint written by `save_checkpoint` for a flight of `identity`.

    Raises CheckpointError in one line: missing, truncated or corrupt (not JSON, checksum
    mismatch, fields missing or malformed), another format or version, another identity.
    Reads `<path>.new` when `path` is missing (a crash in the middle of save_checkpoint).
    """
    path = Path(path)
    if not path.exists() and pending_path(path).exists():
        path = pending_path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except FileNotFoundError:
        raise CheckpointError(f'{path}: no such FDM checkpoint file') from None
    except (OSError, UnicodeDecodeError) as error:
        raise CheckpointError(f'{path}: not a readable FDM checkpoint ({error})') from None
    try:
        top = json.loads(text)
    except json.JSONDecodeError as error:
        raise CheckpointError(f'{path}: not a readable FDM checkpoint (truncated or corrupt: '
                              f'{error})') from None
    if not isinstance(top, dict) or top.get('format') != FORMAT_NAME:
        found = top.get('format') if isinstance(top, dict) else None
        raise CheckpointError(f'{path}: not an FDM checkpoint (format {found!r}, expected '
                              f'{FORMAT_NAME!r})')
    if top.get('format_version') != FORMAT_VERSION:
        raise CheckpointError(f'{path}: checkpoint format version {top.get("format_version")}, '
                              f'this software reads version {FORMAT_VERSION}')
    body = top.get('body')
    try:
        intact = hashlib.sha256(_canonical(body).encode()).hexdigest() == top.get('sha256')
    except (TypeError, ValueError):
        intact = False
    if not isinstance(body, dict) or not intact:
        raise CheckpointError(f'{path}: corrupt FDM checkpoint (checksum mismatch)')
    found = body.get('identity')
    if not isinstance(found, dict):
        raise CheckpointError(f'{path}: corrupt FDM checkpoint (no identity)')
    for name, value in identity.items():
        if found.get(name) != value:
            what = ('other FDM parameters' if name == 'fdm_hash'
                    else f'another flight: {name} {found.get(name)!r} there, {value!r} here')
            raise CheckpointError(f'{path}: checkpoint of {what}; start without resume (and '
                                  'another checkpoint file) for a new flight')
    try:
        counters = body['counters']
        checkpoint = FdmCheckpoint(
            identity=found, step=int(body['step']), state=_floats(body, 'state', 13),
            controls=_floats(body, 'controls', 4), clamped_count=int(body['clamped_count']),
            command=_floats(body, 'command', 4), any_command=bool(body['any_command']),
            last_command_step=int(body['last_command_step']),
            last_command_ns=int(body['last_command_ns']),
            commanded_step=int(body['commanded_step']), phase=str(body['phase']),
            counters={k: int(counters[k]) for k in COUNTERS})
    except (KeyError, TypeError, ValueError) as error:
        raise CheckpointError(f'{path}: inconsistent FDM checkpoint ({error})') from None
    if checkpoint.step < 0 or not checkpoint.last_command_step <= checkpoint.step:
        raise CheckpointError(f'{path}: inconsistent FDM checkpoint (step {checkpoint.step}, '
                              f'last command at step {checkpoint.last_command_step})')
    return checkpoint
