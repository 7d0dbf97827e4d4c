"""`mi controller ...`: fly the tracker on the Drift FDM and plot it; measure settling times."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mi_common.fileio import atomic_write, write_png
from mi_controller.errors import ControllerError

if TYPE_CHECKING:
    from mi_controller.scenarios import ClosedLoopRun

DEG = 180 / np.pi
# The names of mi_controller.scenarios.SCENARIOS, repeated so `mi` starts without loading the FDM.
SCENARIO_CHOICES = ('line', 'turn', 'transition')


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `controller` command group."""
    group = subparsers.add_parser('controller', help='closed-loop primitive tracking controller')
    commands = group.add_subparsers(dest='command', metavar='COMMAND', required=True)
    fly = commands.add_parser('fly', help='fly a scenario closed loop on the FDM and plot it')
    fly.add_argument('--scenario', choices=SCENARIO_CHOICES, default='transition')
    fly.add_argument('--duration', type=float, default=40.0, help='[s] (default 40)')
    fly.add_argument('--out', type=Path, required=True, help='PNG file to write')
    fly.add_argument('--csv', type=Path, help='also write the histories as CSV')
    fly.add_argument('--overwrite', action='store_true', help='replace existing output files')
    fly.set_defaults(handler=_fly)
    settle = commands.add_parser(
        'settling', help='settling time from the nominal offset in each eq. 1 state')
    settle.add_argument('--airspeed', type=float, default=22.0, help='[m/s] level trim')
    settle.add_argument('--horizon', type=float, default=20.0, help='[s] run length')
    settle.add_argument('--band', type=float, default=0.1,
                        help='settling band as a fraction of each nominal offset')
    settle.set_defaults(handler=_settling)


def _fly(args: argparse.Namespace) -> int:
    from mi_controller.scenarios import build_scenario, fly_closed_loop

    if args.duration <= 0:
        raise ControllerError(f'--duration must be > 0, got {args.duration}')
    scenario = build_scenario(args.scenario, duration=args.duration)
    run = fly_closed_loop(scenario.reference, scenario.state, scenario.controls,
                          scenario.duration)
    _plot(run, f'{args.scenario}: reference vs flown (Drift FDM, 100 Hz)', args.out,
          args.overwrite)
    if args.csv is not None:
        _write_csv(run, args.csv, args.overwrite)
    half = run.time >= run.time[-1] / 2
    print(f'{args.scenario}: {run.time[-1]:.1f} s, position error mean '
          f'{run.position_error.mean():.2f} m, max {run.position_error.max():.2f} m; second '
          f'half mean {run.position_error[half].mean():.2f} m, max '
          f'{run.position_error[half].max():.2f} m; L1 blend max {run.blend.max():.2f}')
    print(f'wrote {args.out}' + (f' and {args.csv}' if args.csv else ''))
    return 0


def _settling(args: argparse.Namespace) -> int:
    from mi_controller.settling import NOMINAL_OFFSETS, STATE_NAMES, settling_times

    times = settling_times(airspeed=args.airspeed, band_fraction=args.band, horizon=args.horizon)
    units = ('deg',) * 5 + ('m/s',) + ('deg/s',) * 3
    print(f'{"state":>6} {"x0":>9} {"t_settle [s]":>13} {"w = t/x0 (SI)":>14}')
    for name, x0, unit, t in zip(STATE_NAMES, NOMINAL_OFFSETS, units, times, strict=True):
        shown = x0 if unit == 'm/s' else x0 * DEG
        print(f'{name:>6} {shown:6.1f} {unit:<5} {t:10.2f} {t / x0:14.3f}')
    return 0


def _write_csv(run: ClosedLoopRun, path: Path, overwrite: bool) -> None:
    names = ('alpha', 'beta', 'phi', 'theta', 'psi', 'u', 'p', 'q', 'r')
    header = (['time', 'pn', 'pe', 'pd', 'ref_pn', 'ref_pe', 'ref_pd']
              + list(names) + [f'ref_{n}' for n in names]
              + ['elevator', 'aileron', 'rudder', 'throttle', 'position_error', 'cross_track',
                 'blend'])
    table = np.column_stack([run.time, run.position, run.reference_position, run.eq1,
                             run.reference_state, run.controls, run.position_error,
                             run.cross_track, run.blend])
    atomic_write(path, lambda f: np.savetxt(f, table, delimiter=',', fmt='%.6g',
                                            header=','.join(header), comments=''), overwrite)


def _plot(run: ClosedLoopRun, title: str, path: Path, overwrite: bool) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    t = run.time
    fig, axes = plt.subplots(3, 3, figsize=(15, 11))
    ax = axes[0, 0]
    ax.plot(run.reference_position[:, 1], run.reference_position[:, 0], 'k--', label='reference')
    ax.plot(run.position[:, 1], run.position[:, 0], 'C0', label='flown')
    ax.set(xlabel='east [m]', ylabel='north [m]', title='top view')
    ax.set_aspect('equal', adjustable='datalim')
    ax.legend()
    ax = axes[0, 1]
    ax.plot(t, -run.reference_position[:, 2], 'k--', label='reference')
    ax.plot(t, -run.position[:, 2], 'C0', label='flown')
    ax.set(xlabel='t [s]', ylabel='altitude [m]', title='altitude')
    ax.legend()
    ax = axes[0, 2]
    ax.plot(t, run.position_error, label='position error [m]')
    ax.plot(t, run.cross_track, label='cross-track [m]')
    ax2 = ax.twinx()
    ax2.plot(t, run.blend, 'C3:', label='L1 blend weight')
    ax2.set(ylabel='blend [-]', ylim=(-0.05, 1.05))
    ax2.legend(loc='center right')
    ax.set(xlabel='t [s]', title='tracking error')
    ax.legend(loc='upper right')
    ax = axes[1, 0].twinx()
    ax.plot(t, np.unwrap(run.reference_state[:, 4]) * DEG, 'C2--', lw=1)
    ax.plot(t, np.unwrap(run.eq1[:, 4]) * DEG, 'C2', label='psi (right axis)')
    ax.set(ylabel='heading psi [deg]')
    ax.legend(loc='lower right')
    panels = ((axes[1, 0], (2, 3), ('phi', 'theta'), DEG, 'roll, pitch [deg]'),
              (axes[1, 1], (0, 1), ('alpha', 'beta'), DEG, 'flow angles [deg]'),
              (axes[1, 2], (5,), ('u',), 1.0, 'forward speed u [m/s]'),
              (axes[2, 0], (6, 7, 8), ('p', 'q', 'r'), DEG, 'body rates [deg/s]'))
    for ax, columns, names, scale, label in panels:
        for k, (column, name) in enumerate(zip(columns, names, strict=True)):
            ax.plot(t, run.reference_state[:, column] * scale, f'C{k}--', lw=1)
            ax.plot(t, run.eq1[:, column] * scale, f'C{k}', label=name)
        ax.set(xlabel='t [s]', ylabel=label)
        ax.legend(loc='upper left')
    ax = axes[2, 1]
    for k, name in enumerate(('elevator', 'aileron', 'rudder')):
        ax.plot(t, run.controls[:, k] * DEG, f'C{k}', label=name)
    ax.set(xlabel='t [s]', ylabel='deflection [deg]', title='surfaces (commanded)')
    ax.legend()
    ax = axes[2, 2]
    ax.plot(t, run.controls[:, 3], 'C0')
    ax.set(xlabel='t [s]', ylabel='throttle [-]', title='throttle (commanded)', ylim=(-0.05, 1.05))
    fig.suptitle(f'{title}; dashed: reference')
    write_png(fig, path, overwrite, dpi=90)
