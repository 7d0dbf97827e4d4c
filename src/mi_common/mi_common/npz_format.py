"""Versioned `.npz` files with a JSON metadata array and a SHA-256 of every other array.

The layout of the primitive and connection libraries and the Monte Carlo tallies (mi_planner),
read also by the controller (mi_common.catalogue): NumPy's zip of arrays (no pickles), the
array `meta` holding UTF-8 JSON with `format`, `format_version` and `digests` (one SHA-256 per
array) plus whatever the caller adds. Reading checks all of it and raises the caller's error
type (a FileFormatError by default) naming the problem.
"""

import hashlib
import json
import zipfile
from pathlib import Path

import numpy as np

from mi_common.errors import FileFormatError, MiError
from mi_common.fileio import atomic_write


def digest(array: np.ndarray) -> str:
    """SHA-256 (hex) of an array's bytes in C order."""
    return hashlib.sha256(np.ascontiguousarray(array).tobytes()).hexdigest()


def write_npz(path: Path, format_name: str, format_version: int, arrays: dict[str, np.ndarray],
              meta: dict, overwrite: bool = False) -> None:
    """Write `arrays` and `meta` (plus format, version and digests) to `path` atomically."""
    full = {'format': format_name, 'format_version': format_version, **meta,
            'digests': {k: digest(v) for k, v in arrays.items()}}
    blob = np.frombuffer(json.dumps(full).encode(), dtype=np.uint8)
    atomic_write(path, lambda f: np.savez_compressed(f, meta=blob, **arrays), overwrite)


def read_npz(path: Path, format_name: str, format_version: int, what: str,
             error: type[MiError] = FileFormatError) -> tuple[dict[str, np.ndarray], dict]:
    """Read and check a file written by `write_npz`; returns (arrays, meta).

    `what` names the kind of file in messages ("connection library"). Raises `error` for a
    missing file, an unreadable (truncated or corrupt) zip, missing or corrupt metadata, another
    format, another format version, a missing array or a checksum mismatch.
    """
    path = Path(path)
    if not path.is_file():
        raise error(f'{path}: no such {what} file')
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except (zipfile.BadZipFile, EOFError, ValueError, OSError, KeyError) as reason:
        raise error(f'{path}: not a readable {what} file (truncated or corrupt: '
                    f'{reason})') from None
    if 'meta' not in data:
        raise error(f'{path}: not a {what} (no metadata)')
    try:
        meta = json.loads(data.pop('meta').tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as reason:
        raise error(f'{path}: corrupt metadata ({reason})') from None
    if not isinstance(meta, dict) or meta.get('format') != format_name:
        found = meta.get('format') if isinstance(meta, dict) else None
        raise error(f'{path}: not a {what} (format {found!r}, expected {format_name!r})')
    if meta.get('format_version') != format_version:
        raise error(f'{path}: format version {meta.get("format_version")}, this software '
                           f'reads version {format_version}: rebuild the {what}')
    digests = meta.get('digests')
    if not isinstance(digests, dict):
        raise error(f'{path}: corrupt metadata (no array digests)')
    for name, expected in digests.items():
        if name not in data:
            raise error(f'{path}: array {name!r} is missing')
        if digest(data[name]) != expected:
            raise error(f'{path}: array {name!r} is corrupt (checksum mismatch)')
    return data, meta
