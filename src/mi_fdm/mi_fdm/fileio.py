"""Atomic file writes shared by every package (libraries, connections, fields, checkpoints)."""

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from mi_fdm.errors import MiError


class FileExistsRefusedError(MiError):
    """The target file exists and overwriting was not asked for."""


def atomic_write(path: Path, write: Callable[[BinaryIO], None], overwrite: bool = False) -> None:
    """Write a file through `write(binary_file)` into a temporary file, then rename it into place.

    Refuses an existing `path` unless `overwrite`; a crash never leaves a half-written file.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsRefusedError(f'{path} exists; pass --overwrite to replace it')
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f'.{path.name}.', suffix='.tmp')
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual permissions
    try:
        with os.fdopen(fd, 'wb') as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
