"""File helpers shared by every package: atomic writes (libraries, connections, fields,
Monte Carlo checkpoints, figures) and `package://` file names in parameters."""

import importlib.util
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from mi_common.errors import MiError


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



def write_png(figure, path: Path, overwrite: bool = False, dpi: int = 100) -> None:
    """Lay out a matplotlib `figure`, write it to `path` as PNG (atomic_write: refuses an
    existing file unless `overwrite`) and close it."""
    import matplotlib.pyplot as plt

    try:
        figure.tight_layout()
        atomic_write(path, lambda stream: figure.savefig(stream, format='png', dpi=dpi),
                     overwrite)
    finally:
        plt.close(figure)


PACKAGE_SCHEME = 'package://'


def package_path(name: str) -> Path:
    """The file a parameter names: a path as given, or `package://<package>/<file>` for a file
    inside the installed Python package <package> (found without importing it; the form of ROS
    resource URLs), e.g. package://mi_planner/data/library.npz. Raises MiError for an unknown
    package."""
    if not name.startswith(PACKAGE_SCHEME):
        return Path(name)
    package, _, rest = name[len(PACKAGE_SCHEME):].partition('/')
    spec = importlib.util.find_spec(package) if package.isidentifier() else None
    if spec is None or not spec.submodule_search_locations:
        raise MiError(f'{name}: no installed Python package {package!r}')
    return Path(next(iter(spec.submodule_search_locations))) / rest
