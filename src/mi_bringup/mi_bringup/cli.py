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

# Packages whose `commands` module contributes a sub-command group, in help order.
COMMAND_MODULES = (
    'mi_fdm.commands',
    'mi_controller.commands',
    'mi_bringup.commands',
    'mi_bringup.graph_commands',
    'mi_bringup.run_commands',
    'mi_sensor.commands',
    'mi_lab.library_commands',
    'mi_lab.connection_commands',
    'mi_lab.plan_commands',
    'mi_lab.montecarlo_commands',
    'mi_lab.experiment_commands',
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='mi', description='Maneuver Interruption planner for the ZOHD Drift (ROS 2).')
    groups = parser.add_subparsers(dest='group', metavar='COMMAND', required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(groups)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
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
