"""`mi library ...`: build, inspect and plot the primitive library."""

import argparse
import csv
import io
import math
from pathlib import Path

import numpy as np

from mi_common.fileio import FileExistsRefusedError, atomic_write, write_png
from mi_fdm.params import DRIFT, params_hash
from mi_planner.library import DEFAULT_LIBRARY, KIND_FIGHTER, Library, load_library, save_library


def register(subparsers: argparse._SubParsersAction) -> None:
    group = subparsers.add_parser('library', help='build, inspect and plot the primitive library')
    commands = group.add_subparsers(dest='command', required=True)

    build = commands.add_parser('build', help='fly every trim and maneuver on the FDM')
    build.add_argument('--out', type=Path, default=DEFAULT_LIBRARY,
                       help=f'library file to write (default {DEFAULT_LIBRARY})')
    build.add_argument('--report', type=Path, default=None,
                       help='CSV of every maneuver design: kept, reason, re-fly errors '
                            '(default: beside --out, .csv)')
    build.add_argument('--overwrite', action='store_true', help='replace existing files')
    build.set_defaults(handler=_build)

    info = commands.add_parser('info', help='counts, durations and envelope of a library')
    info.add_argument('library', type=Path, nargs='?', default=DEFAULT_LIBRARY)
    info.set_defaults(handler=_info)

    plot = commands.add_parser('plot', help='PNG of all maneuver paths and the BFMs in 3D')
    plot.add_argument('library', type=Path, nargs='?', default=DEFAULT_LIBRARY)
    plot.add_argument('--out', type=Path, required=True, help='PNG file to write')
    plot.add_argument('--overwrite', action='store_true')
    plot.set_defaults(handler=_plot)


def _build(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from mi_lab.library_builder import build_library

    report_path = args.report or args.out.with_suffix('.csv')
    for path in (args.out, report_path):
        if path.exists() and not args.overwrite:
            raise FileExistsRefusedError(f'{path} exists; pass --overwrite to replace it')
    bar = tqdm(total=1, unit='maneuver', desc='flying')

    def progress(done: int, total: int, name: str) -> None:
        bar.total = total
        bar.n = done
        bar.set_postfix_str(name)
        bar.refresh()

    library, reports = build_library(progress=progress)
    bar.close()
    save_library(args.out, library, overwrite=args.overwrite)

    table = io.StringIO()
    writer = csv.writer(table)
    writer.writerow(['name', 'kept', 'reason', 'duration_s', 'refly_mean_m', 'refly_max_m'])
    writer.writerows([r.name, int(r.kept), r.reason, f'{r.duration:.2f}',
                      f'{r.refly_mean_error:.3f}', f'{r.refly_max_error:.3f}'] for r in reports)
    atomic_write(report_path, lambda f: f.write(table.getvalue().encode()), overwrite=True)
    dropped = [r for r in reports if not r.kept]
    errors = np.array([r.refly_max_error for r in reports if r.kept])
    print(f'wrote {args.out}: {len(library.trims)} trims, {len(library.maneuvers)} maneuvers '
          f'({len(dropped)} of {len(reports)} designs dropped)')
    print(f're-fly position error over kept maneuvers: median of max {np.median(errors):.2f} m, '
          f'worst {errors.max():.2f} m; per maneuver in {report_path}')
    for r in dropped:
        print(f'  dropped {r.name}: {r.reason}')
    return 0


def _load(path: Path) -> Library:
    return load_library(path, fdm_hash=params_hash(DRIFT))


def _info(args: argparse.Namespace) -> int:
    lib = _load(args.library)
    durations = np.array([m.duration for m in lib.maneuvers])
    states = np.vstack([m.state for m in lib.maneuvers])
    print(f'library {args.library}  id {lib.library_id}  generator {lib.generator_version}')
    print(f'  sample period {lib.sample_period:g} s, FDM hash {lib.fdm_hash[:16]}')
    print(f'  {len(lib.trims)} trims, {len(lib.maneuvers)} maneuvers '
          f'({sum(m.kind == KIND_FIGHTER for m in lib.maneuvers)} basic fighter maneuvers), '
          f'{len(states)} samples')
    print(f'  maneuver durations: min {durations.min():.1f} s, median '
          f'{np.median(durations):.1f} s, max {durations.max():.1f} s')
    print('  trims:')
    for t in lib.trims:
        print(f'    {t.id:2d} {t.name:14s} V {t.airspeed:5.1f} m/s  gamma '
              f'{math.degrees(t.flight_path_angle):5.1f} deg  turn '
              f'{math.degrees(t.turn_rate):6.1f} deg/s  throttle {t.controls[3]:.2f}')
    names = ('alpha', 'beta', 'phi', 'theta', 'u', 'p', 'q', 'r')
    columns = (0, 1, 2, 3, 5, 6, 7, 8)
    units = ('deg', 'deg', 'deg', 'deg', 'm/s', 'deg/s', 'deg/s', 'deg/s')
    print('  envelope over all maneuver samples:')
    for name, col, unit in zip(names, columns, units, strict=True):
        v = states[:, col]
        v = v if unit == 'm/s' else np.degrees(v)
        print(f'    {name:5s} {v.min():8.1f} .. {v.max():7.1f} {unit}')
    return 0


def _plot(args: argparse.Namespace) -> int:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    lib = _load(args.library)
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
    write_png(fig, args.out, args.overwrite, dpi=110)
    print(f'wrote {args.out}')
    return 0
