"""What `mi library ...` writes and prints about a primitive library: the build's re-fly report
(library_build.csv), its summary, the `info` description and the `plot` PNG.

Angles are printed in degrees, speeds in m/s; positions are NED [m] (plotted east, north, up).
matplotlib is imported inside `plot_library` only.
"""

import csv
import io
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mi_common.fileio import atomic_write, write_png
from mi_planner.library import KIND_FIGHTER, Library, save_library

if TYPE_CHECKING:  # the builder brings the FDM: imported when building only
    from mi_lab.library_builder import ManeuverReport


def report_csv(reports: Sequence['ManeuverReport']) -> str:
    """library_build.csv: per maneuver design kept, reason, duration [s], re-fly errors [m]."""
    table = io.StringIO()
    writer = csv.writer(table)
    writer.writerow(['name', 'kept', 'reason', 'duration_s', 'refly_mean_m', 'refly_max_m'])
    writer.writerows([r.name, int(r.kept), r.reason, f'{r.duration:.2f}',
                      f'{r.refly_mean_error:.3f}', f'{r.refly_max_error:.3f}'] for r in reports)
    return table.getvalue()


def build_summary(library: Library, reports: Sequence['ManeuverReport'], out: Path,
                  report_path: Path) -> list[str]:
    """The lines `mi library build` prints: counts, re-fly errors, the dropped designs."""
    dropped = [r for r in reports if not r.kept]
    errors = np.array([r.refly_max_error for r in reports if r.kept])
    lines = [f'wrote {out}: {len(library.trims)} trims, {len(library.maneuvers)} maneuvers '
             f'({len(dropped)} of {len(reports)} designs dropped)',
             f're-fly position error over kept maneuvers: median of max '
             f'{np.median(errors):.2f} m, worst {errors.max():.2f} m; per maneuver in '
             f'{report_path}']
    return lines + [f'  dropped {r.name}: {r.reason}' for r in dropped]


def build_files(out: Path, report_path: Path, overwrite: bool = False,
                progress: Callable[[int, int, str], None] | None = None) -> list[str]:
    """`mi library build`: build the library (`build_library`), save it to `out` and its
    re-fly report to `report_path`; the summary lines."""
    from mi_lab.library_builder import build_library

    library, reports = build_library(progress=progress)
    save_library(out, library, overwrite=overwrite)
    text = report_csv(reports)
    atomic_write(report_path, lambda f: f.write(text.encode()), overwrite=True)
    return build_summary(library, reports, out, report_path)


def describe_library(lib: Library, path: Path) -> list[str]:
    """`mi library info`: identity, counts, durations, the trims and the state envelope."""
    durations = np.array([m.duration for m in lib.maneuvers])
    states = np.vstack([m.state for m in lib.maneuvers])
    lines = [f'library {path}  id {lib.library_id}  generator {lib.generator_version}',
             f'  sample period {lib.sample_period:g} s, FDM hash {lib.fdm_hash[:16]}',
             f'  {len(lib.trims)} trims, {len(lib.maneuvers)} maneuvers '
             f'({sum(m.kind == KIND_FIGHTER for m in lib.maneuvers)} basic fighter maneuvers), '
             f'{len(states)} samples',
             f'  maneuver durations: min {durations.min():.1f} s, median '
             f'{np.median(durations):.1f} s, max {durations.max():.1f} s',
             '  trims:']
    for t in lib.trims:
        lines.append(f'    {t.id:2d} {t.name:14s} V {t.airspeed:5.1f} m/s  gamma '
                     f'{math.degrees(t.flight_path_angle):5.1f} deg  turn '
                     f'{math.degrees(t.turn_rate):6.1f} deg/s  throttle {t.controls[3]:.2f}')
    names = ('alpha', 'beta', 'phi', 'theta', 'u', 'p', 'q', 'r')
    columns = (0, 1, 2, 3, 5, 6, 7, 8)
    units = ('deg', 'deg', 'deg', 'deg', 'm/s', 'deg/s', 'deg/s', 'deg/s')
    lines.append('  envelope over all maneuver samples:')
    for name, col, unit in zip(names, columns, units, strict=True):
        v = states[:, col]
        v = v if unit == 'm/s' else np.degrees(v)
        lines.append(f'    {name:5s} {v.min():8.1f} .. {v.max():7.1f} {unit}')
    return lines


def plot_library(lib: Library, path: Path, overwrite: bool = False) -> None:
    """`mi library plot`: every maneuver from the origin seen from above, the BFMs in 3-D."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(15, 6.5))
    top = fig.add_subplot(1, 2, 1)
    for m in lib.maneuvers:
        style = dict(lw=1.6, color='C3') if m.kind == KIND_FIGHTER else dict(lw=0.5, alpha=0.5)
        top.plot(m.position[:, 1], m.position[:, 0], **style)
    top.set_aspect('equal')
    top.set_xlabel('east [m]')
    top.set_ylabel('north [m]')
    top.set_title(f'{len(lib.maneuvers)} maneuvers from the origin, heading north '
                  '(BFMs in red)')
    bfm = fig.add_subplot(1, 2, 2, projection='3d')
    fighters = [m for m in lib.maneuvers if m.kind == KIND_FIGHTER]
    for m in fighters:
        bfm.plot(m.position[:, 1], m.position[:, 0], -m.position[:, 2], label=m.name)
    if fighters:
        points = np.vstack([m.position for m in fighters])
        bfm.set_box_aspect(np.ptp(points, axis=0)[[1, 0, 2]] + 1.0)  # equal scale on all axes
    bfm.set_xlabel('east [m]')
    bfm.set_ylabel('north [m]')
    bfm.set_zlabel('height [m]')
    bfm.set_title('basic fighter maneuvers')
    bfm.legend()
    write_png(fig, path, overwrite, dpi=110)
