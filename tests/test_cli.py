"""The `mi` command line as a shell user meets it."""

import os
import subprocess
import sys


def test_a_reader_that_goes_away_stops_mi_quietly():
    # `mi library info | head -0`: the reader is gone before mi writes a line
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        process = subprocess.run([sys.executable, '-m', 'mi_bringup.cli', 'library', 'info'],
                                 stdout=write_end, stderr=subprocess.PIPE, timeout=60)
    finally:
        os.close(write_end)
    assert process.returncode == 141, process.stderr  # 128 + SIGPIPE, as a shell reports it
    assert process.stderr.decode() == ''


def test_a_command_loads_only_its_own_group():
    """`mi topic ...` builds the topic group alone, without the planner's numba kernels (its
    start-up is what a live run waits for), and the table says what each module registers."""
    probe = ('import sys; from mi_bringup.cli import build_parser; '
             "build_parser(['topic', 'list']); print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                         timeout=60, check=True).stdout
    assert out.strip() == 'False'
    import argparse
    import importlib

    from mi_bringup.cli import COMMAND_MODULES, build_parser

    for module, names in COMMAND_MODULES.items():
        groups = argparse.ArgumentParser().add_subparsers()
        importlib.import_module(module).register(groups)
        assert tuple(groups.choices) == names, module
    every = [n for names in COMMAND_MODULES.values() for n in names]
    assert list(build_parser(['--help'])._subparsers._group_actions[0].choices) == every
