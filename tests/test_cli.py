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
