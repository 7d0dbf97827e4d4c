"""What a primitive library offers a plan: its content id and, per primitive, kind, trims and
number of samples.

The controller holds no library (a MotionPlan carries its own reference samples), but with the
catalogue of the planner's library it refuses plans of another library or naming primitives and
samples that library does not have (mi_controller.conversions.check_plan_library). The library
file is mi_planner.library's (written through mi_common.npz_format); its identity (format name
and version, primitive kinds, and the content id `library_id_of`) lives here, on the ground
floor, so that both packages take it from one place. `read_catalogue` reads only the file's
table of contents, checksums checked.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mi_common.errors import FileFormatError
from mi_common.npz_format import read_npz

LIBRARY_FORMAT = 'mi-primitive-library'
LIBRARY_FORMAT_VERSION = 1
KIND_MANEUVER = 'maneuver'  # trim to trim
KIND_FIGHTER = 'fighter'    # basic fighter maneuver (loop, Immelmann, barrel roll)
KINDS = (KIND_MANEUVER, KIND_FIGHTER)


def library_id_of(digests: dict[str, str]) -> str:
    """Content id of a primitive library (16 hex digits): a SHA-256 over the SHA-256 of each of
    its file's arrays (mi_common.npz_format.digest), by array name."""
    return hashlib.sha256(json.dumps(digests, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class PrimitiveCatalogue:
    """Table of contents of a primitive library: trims 0..trim_count-1 and, per maneuver id,
    its kind (KINDS), (start trim, end trim) and number of samples."""

    library_id: str
    trim_count: int
    maneuver_kinds: tuple[str, ...]
    maneuver_trims: tuple[tuple[int, int], ...]
    maneuver_samples: tuple[int, ...]


def read_catalogue(path: Path) -> PrimitiveCatalogue:
    """The catalogue of a primitive library file; raises FileFormatError in one line for a
    missing, truncated, corrupt or inconsistent file or one of another format."""
    data, meta = read_npz(Path(path), LIBRARY_FORMAT, LIBRARY_FORMAT_VERSION, 'primitive library')
    try:
        offsets = data['maneuver_offsets']
        trims = data['maneuver_trims']
        kinds = tuple(str(k) for k in meta['maneuver_kinds'])
        trim_count = len(meta['trim_names'])
        samples = np.diff(offsets)
        n = len(kinds)
        if offsets.shape != (n + 1,) or trims.shape != (n, 2) or np.any(samples < 1) \
                or set(kinds) - set(KINDS) or np.any(trims < 0) or np.any(trims >= trim_count):
            raise ValueError(f'{n} maneuvers: offsets, trims or kinds do not fit')
        return PrimitiveCatalogue(
            library_id=library_id_of(meta['digests']), trim_count=trim_count,
            maneuver_kinds=kinds, maneuver_trims=tuple((int(a), int(b)) for a, b in trims),
            maneuver_samples=tuple(int(k) for k in samples))
    except (KeyError, TypeError, ValueError) as error:
        raise FileFormatError(f'{path}: inconsistent primitive library ({error})') from None
