"""`mi field ...`: generate, check and draw obstacle fields (conventions in mi_sensor.field).

matplotlib is imported inside `show` only.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mi_sensor.field import Field, dump_field, field_from_seed, load_field, save_field


def register(subparsers: argparse._SubParsersAction) -> None:
    field = subparsers.add_parser('field', help='generate, check and draw obstacle fields')
    commands = field.add_subparsers(dest='field_command', metavar='SUBCOMMAND', required=True)

    generate = commands.add_parser(
        'generate', help="a random field of the paper's kind (3 circles, 4 walls, 750 m)")
    generate.add_argument('--seed', type=int, required=True, metavar='N',
                          help='seed of numpy.random.default_rng; same seed, same field')
    generate.add_argument('--out', type=Path, metavar='FILE',
                          help='YAML file to write (default: print to stdout)')
    generate.add_argument('--overwrite', action='store_true', help='replace an existing FILE')
    generate.set_defaults(handler=_generate)

    show = commands.add_parser('show', help='draw a field, its corridor, start and goal line')
    source = show.add_mutually_exclusive_group(required=True)
    source.add_argument('file', nargs='?', type=Path, metavar='FILE', help='field YAML file')
    source.add_argument('--seed', type=int, metavar='N', help='draw the field of seed N')
    show.add_argument('--out', type=Path, required=True, metavar='PNG', help='image to write')
    show.add_argument('--overwrite', action='store_true', help='replace an existing PNG')
    show.set_defaults(handler=_show)

    check = commands.add_parser('check', help='validate a field file (one line: ok or error)')
    check.add_argument('file', type=Path, metavar='FILE')
    check.set_defaults(handler=_check)


def _summary(field: Field) -> str:
    kinds = [type(o).__name__.lower() for o in field.obstacles]
    return (f'{kinds.count("circle")} circles, {kinds.count("segment")} walls, '
            f'{field.length:g} m x {field.width:g} m')


def _generate(args: argparse.Namespace) -> int:
    field = field_from_seed(args.seed)
    if args.out is None:
        sys.stdout.write(dump_field(field))
        return 0
    save_field(field, args.out, overwrite=args.overwrite)
    print(f'wrote {args.out}: seed {args.seed}, {_summary(field)}')
    return 0


def _check(args: argparse.Namespace) -> int:
    field = load_field(args.file)
    print(f'ok: {args.file}: {_summary(field)}')
    return 0


def _show(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    from mi_common.fileio import write_png
    from mi_sensor.geometry import Circle
    from mi_sensor.plotting import draw_field

    field = load_field(args.file) if args.file is not None else field_from_seed(args.seed)
    # Drawn with east to the right and north up, as a map.
    figure, axes = plt.subplots(figsize=(5, 8))
    x_min, y_min, x_max, y_max = field.corridor
    draw_field(axes, field, alpha=0.6, corridor_color='tab:blue')
    axes.plot([y_min, y_max], [x_max, x_max], color='tab:green', lw=2, label='goal line')
    for obstacle in field.obstacles:
        label_x, label_y = ((obstacle.cx, obstacle.cy) if isinstance(obstacle, Circle) else
                            ((obstacle.x0 + obstacle.x1) / 2, (obstacle.y0 + obstacle.y1) / 2))
        axes.annotate(str(obstacle.id), (label_y, label_x), ha='center', va='center')
    axes.plot([0.0], [0.0], marker='^', color='k', ms=10, ls='', label='start (heading north)')
    axes.set_xlabel('east y [m]')
    axes.set_ylabel('north x [m]')
    axes.set_aspect('equal')
    axes.set_xlim(y_min - 50, y_max + 50)
    axes.set_ylim(x_min - 50, x_max + 50)
    title = f'seed {field.seed}' if field.seed is not None else str(args.file)
    axes.set_title(f'obstacle field, {title}')
    axes.legend(loc='lower right', fontsize='small')
    write_png(figure, args.out, args.overwrite)
    print(f'wrote {args.out}')
    return 0
