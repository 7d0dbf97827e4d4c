"""`mi fdm ...`: trim the Drift, print its envelope, linearize it beside the paper's eq. 3-4,
export it to JSBSim, check it against NASA's NESC cases and JSBSim (`check-references`)."""

from __future__ import annotations

import argparse
import math

import numpy as np


def register(subparsers: argparse._SubParsersAction) -> None:
    fdm = subparsers.add_parser(
        'fdm', help='Drift flight model: trim, envelope, linearization, references')
    commands = fdm.add_subparsers(dest='fdm_command', metavar='SUBCOMMAND', required=True)

    trim = commands.add_parser('trim', help='trim state and controls of a steady flight')
    trim.add_argument('--airspeed', type=float, default=22.0, metavar='V', help='[m/s]')
    trim.add_argument('--gamma', type=float, default=0.0, metavar='DEG',
                      help='flight-path angle [deg], positive climbing')
    trim.add_argument('--turn-rate', type=float, default=0.0, metavar='DEG_S',
                      help='heading rate [deg/s], positive right (clockwise from above)')
    trim.add_argument('--altitude', type=float, default=100.0, metavar='M', help='[m]')
    trim.set_defaults(handler=_trim)

    envelope = commands.add_parser(
        'envelope', help='stall angle, level airspeed range and steepest climb')
    envelope.add_argument('--airspeed', type=float, default=22.0, metavar='V',
                          help='airspeed of the climb limit [m/s]')
    envelope.set_defaults(handler=_envelope)

    linearize = commands.add_parser(
        'linearize', help="A/B matrices at a level trim beside the paper's eq. 3 and eq. 4")
    linearize.add_argument('--airspeed', type=float, default=22.0, metavar='V', help='[m/s]')
    linearize.set_defaults(handler=_linearize)

    export = commands.add_parser(
        'export-jsbsim', help='write a JSBSim aircraft file of the Drift from DriftParams')
    export.add_argument('directory', metavar='DIR',
                        help='JSBSim root to write aircraft/mi_drift/mi_drift.xml (and the '
                             'planet file beside it) into')
    export.add_argument('--overwrite', action='store_true', help='replace existing files')
    export.set_defaults(handler=_export_jsbsim)

    references = commands.add_parser(
        'check-references',
        help="NASA's NESC check cases 1-3 and JSBSim flying the exported Drift (issue 17)")
    references.add_argument('--output', metavar='DIR', default=None,
                            help='also write summary.md, fdm_check.csv and the overlay PNGs '
                                 'there (e.g. docs/results/fdm_check)')
    references.add_argument('--overwrite', action='store_true',
                            help='replace existing files in --output')
    references.set_defaults(handler=_check_references)


def _trim(args: argparse.Namespace) -> int:
    from mi_fdm.trim import trim

    result = trim(args.airspeed, math.radians(args.gamma), math.radians(args.turn_rate),
                  altitude=args.altitude)
    de, da, dr, dt = result.controls
    print(f'trim: V {result.airspeed:.3f} m/s, gamma {math.degrees(result.gamma):.3f} deg, '
          f'turn rate {math.degrees(result.turn_rate):.3f} deg/s')
    print(f'  alpha {math.degrees(result.alpha):8.3f} deg   beta  {math.degrees(result.beta):8.3f}'
          f' deg')
    print(f'  phi   {math.degrees(result.phi):8.3f} deg   theta {math.degrees(result.theta):8.3f}'
          f' deg')
    print(f'  controls: elevator {math.degrees(de):.3f} deg, aileron {math.degrees(da):.3f} deg, '
          f'rudder {math.degrees(dr):.3f} deg, throttle {dt:.4f}')
    print(f'  motion per second (trim frame): dx {result.dx:.4f} m, dy {result.dy:.4f} m, '
          f'dz {result.dz:.4f} m, dpsi {math.degrees(result.dpsi):.4f} deg')
    names = 'pn pe pd u v w e0 e1 e2 e3 p q r'.split()
    print('  state: ' + ', '.join(f'{n} {v:.6g}' for n, v in zip(names, result.state,
                                                                  strict=True)))
    return 0


def _envelope(args: argparse.Namespace) -> int:
    from mi_fdm.model import lift_drag_coefficients, params_array, stall_angle
    from mi_fdm.trim import level_airspeed_limits, max_flight_path_angle

    alpha = stall_angle()
    v_min, v_max = level_airspeed_limits()
    climb = max_flight_path_angle(args.airspeed)
    print(f'critical angle of attack {math.degrees(alpha):.2f} deg '
          f'(CL_max {lift_drag_coefficients(alpha, params_array())[0]:.3f})')
    print(f'level flight {v_min:.2f} .. {v_max:.2f} m/s')
    print(f'steepest straight climb at {args.airspeed:g} m/s: {math.degrees(climb):.2f} deg')
    return 0


def _matrix_rows(name: str, matrix: np.ndarray) -> list[str]:
    rows = [f'{name}:']
    rows += ['  ' + ' '.join(f'{value:10.4g}' for value in row) for row in matrix]
    return rows


def _side_by_side(title: str, ours: np.ndarray, paper: np.ndarray) -> None:
    with np.errstate(divide='ignore', invalid='ignore'):
        ratio = np.where(paper != 0.0, ours / paper, np.nan)
    columns = [_matrix_rows(f'ours {title}', ours), _matrix_rows(f'paper {title}', paper),
               _matrix_rows('ratio ours/paper', ratio)]
    width = max(len(line) for column in columns for line in column) + 3
    for lines in zip(*columns, strict=True):
        print(''.join(line.ljust(width) for line in lines))
    print()


def _eigenvalues(values: np.ndarray) -> str:
    return ', '.join(f'{v.real:.3f}{v.imag:+.3f}j' for v in sorted(values, key=abs))


def _linearize(args: argparse.Namespace) -> int:
    from mi_fdm import paper_model
    from mi_fdm.linearize import TOLERANCE, check_dominant_derivatives, linearize, modes
    from mi_fdm.trim import trim

    model = linearize(trim(args.airspeed))
    print(f'Linearization at level trim, {args.airspeed:g} m/s (ours) and the paper eq. 3-4')
    print('longitudinal x = [u w q theta], u = [de dT]; lateral x = [v p r phi], u = [da dr]\n')
    _side_by_side('A_lon', model.A_lon, paper_model.A_LON)
    _side_by_side('B_lon', model.B_lon, paper_model.B_LON)
    _side_by_side('A_lat', model.A_lat, paper_model.A_LAT)
    _side_by_side('B_lat', model.B_lat, paper_model.B_LAT)
    for label, ours, paper in (('longitudinal', model.A_lon, paper_model.A_LON),
                               ('lateral', model.A_lat, paper_model.A_LAT)):
        print(f'eigenvalues {label} ours : {_eigenvalues(np.linalg.eigvals(ours))}')
        print(f'eigenvalues {label} paper: {_eigenvalues(np.linalg.eigvals(paper))}')
    ours = modes(model.A_lon, model.A_lat)
    print(f'modes (ours): short period {_eigenvalues(ours.short_period)}; phugoid '
          f'{_eigenvalues(ours.phugoid)}; roll {ours.roll.real:.3f}; Dutch roll '
          f'{_eigenvalues(ours.dutch_roll)}; spiral {ours.spiral.real:.4f}')
    unstable = [v for v in np.concatenate((np.linalg.eigvals(paper_model.A_LON),
                                           np.linalg.eigvals(paper_model.A_LAT))) if v.real > 1]
    print(f"paper's right-half-plane eigenvalues (sign printing errors): "
          f'{_eigenvalues(np.array(unstable))}\n')
    print(f'dominant derivatives, target |ours/paper| within {TOLERANCE:.0%} with physical sign')
    print(f'{"name":6} {"ours":>10} {"paper":>10} {"ratio":>7}  sign  result')
    for check in check_dominant_derivatives(model):
        print(f'{check.name:6} {check.ours:10.3f} {check.paper:10.3f} {check.ratio:7.3f}  '
              f'{"ok " if check.sign_ok else "BAD"}   {"PASS" if check.passed else "FAIL"}')
    return 0


def _export_jsbsim(args: argparse.Namespace) -> int:
    import jsbsim

    from mi_fdm.jsbsim_backend import load_fdm
    from mi_fdm.jsbsim_export import PLANET_FILE, export

    path = export(args.directory, overwrite=args.overwrite)
    fdm = load_fdm(path, path.parent / PLANET_FILE, 0.001)  # JsbsimLoadError if it does not
    print(f'wrote {path} (JSBSim {jsbsim.__version__} loads it as {fdm.get_model_name()!r}) and '
          f'{path.parent / PLANET_FILE}')
    return 0


def _check_references(args: argparse.Namespace) -> int:
    from mi_fdm.fdm_check import print_references, run_references, write_references

    refs = run_references()
    if args.output is not None:
        write_references(refs, args.output, args.overwrite)
    print_references(refs)  # its last line: references: N of M within tolerance
    return 0 if all(c.passed for c in refs.checks) else 1
