"""The `mi` command line: one executable, a sub-command group per package.

Each package that has commands exposes `<package>.commands.register(subparsers)`, which adds its
group (e.g. `mi fdm ...`, `mi bag ...`). Handlers import heavy modules (rclpy, matplotlib) lazily.
Errors the user can fix derive from `mi_common.errors.MiError` and print as one line, exit code 2.
"""

import argparse
import importlib
import os
import sys

from mi_common.errors import MiError

# Packages whose `commands` module contributes a sub-command group, in help order, with the
# groups each registers.
COMMAND_MODULES = {
    'mi_fdm.commands': ('fdm',),
    'mi_controller.commands': ('controller',),
    'mi_bringup.commands': ('bag',),
    'mi_bringup.graph_commands': ('launch', 'topic'),
    'mi_bringup.run_commands': ('run', 'replay-planner'),
    'mi_sensor.commands': ('field',),
    'mi_lab.library_commands': ('library',),
    'mi_lab.connection_commands': ('connections',),
    'mi_lab.plan_commands': ('plan',),
    'mi_lab.montecarlo_commands': ('montecarlo',),
    'mi_lab.experiment_commands': ('experiment',),
}


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser of every group, or of only the group `argv` names: `mi topic echo` then
    imports neither the planner nor numba (about 1.5 s of start-up)."""
    parser = argparse.ArgumentParser(
        prog='mi', description='Maneuver Interruption planner for the ZOHD Drift (ROS 2).')
    groups = parser.add_subparsers(dest='group', metavar='COMMAND', required=True)
    first = argv[0] if argv else None
    named = [m for m, names in COMMAND_MODULES.items() if first in names]
    for name in named or COMMAND_MODULES:
        importlib.import_module(name).register(groups)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser(argv).parse_args(argv)
    try:
        result = args.handler(args)
    except MiError as error:
        print(f'mi: error: {error}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # the reader went away (`mi ... | head`): stop quietly, as a filter does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    return int(result or 0)


if __name__ == '__main__':
    sys.exit(main())
