"""Monte Carlo throughput: re-planning decisions per second with 1 and 2 Dask workers, and per
CPU second beside the code of commit e69cac5 (issue 15 point 3: at least 2x).

The same fixed workload (default 2,000 decisions from seed 999, a development seed) runs on a
LocalCluster of 1, then 2 worker processes; workers load the libraries and compile the kernels
before the clock starts. Prints decisions/s, the speed-up, the projected time of the paper's
400,000 decisions beside the target, and whether both tallies are identical (they must be).
Wall time depends on what else the machine runs, so it also prints the machine load and the
workers' CPU seconds: decisions per CPU second is the load-independent figure, and the CPU-based
projection is what an otherwise idle machine would take.

Baseline: the same workload by the code of e69cac5 (before the restructure: its Monte Carlo is
`mi_planner.montecarlo`), from a git worktree of that commit (made with `git worktree add` when
missing), run in a subprocess whose PYTHONPATH is the worktree's src/<package> folders, so it
imports its own modules and not the editable installs (checked: every module of ours it loaded
must lie in the worktree). This code runs the same way in a second subprocess: the chunks in one
process on the same library files, CPU seconds counted after loading them and building the
planner. The bench prints the ratio of the two decisions per CPU second, and whether the tallies
(rows, counts and counters of every chunk) of all runs are identical.

    .venv/bin/python bench/montecarlo.py [--decisions 2000] [--seed 999] [--chunk-decisions 250]
        [--baseline-tree /tmp/mi-e69cac5] [--no-dask]
"""

import argparse
import hashlib
import logging
import os
import time
from pathlib import Path

import numpy as np
from distributed import Client, LocalCluster
from worktree import ROOT, baseline_tree, run_in_tree

from mi_lab.montecarlo import (
    LibraryFiles,
    MonteCarloSettings,
    run_montecarlo,
    worker_planner,
)
from mi_planner.library import DEFAULT_CONNECTIONS, DEFAULT_LIBRARY

PAPER_DECISIONS = 400_000
TARGET_MINUTES = 30.0
BASELINE = 'e69cac5'
TARGET_SPEEDUP = 2.0

# Run in a subprocess, by both codes alike: the chunks in one process, CPU seconds counted
# after loading the libraries and building the planner. argv: Monte Carlo module, workload.
_RUN_CODE = """
import importlib, sys, time
mc = importlib.import_module(sys.argv[1])
decisions, chunk_decisions, seed, library, connections = sys.argv[2:7]
files = mc.LibraryFiles(library, connections)
settings = mc.MonteCarloSettings(decisions=int(decisions), chunk_decisions=int(chunk_decisions))
lib, con = mc.worker_libraries(files)
search = settings.profile.search if hasattr(settings, 'profile') else settings.planner.search
planner = mc.worker_planner(files, search)
start = time.process_time()
done = [mc.run_chunk(lib, con, settings, int(seed), k, planner) for k in range(settings.chunks)]
cpu = time.process_time() - start
result = {'cpu': cpu, 'decisions': sum(c.decisions for c in done),
          'chunks': [[c.chunk, c.rows.tolist(), c.counts.tolist(),
                      [c.interrupted, c.from_trim, c.failed, c.flights, c.crossed]]
                     for c in done]}
"""


def warm(files: LibraryFiles, settings: MonteCarloSettings) -> None:
    worker_planner(files, settings.profile.search)


def cpu_seconds(client) -> float:
    """CPU seconds the workers' processes have used so far, summed."""
    return sum(client.run(time.process_time).values())


def measure(workers: int, files: LibraryFiles, settings: MonteCarloSettings, seed: int):
    """(tally, wall seconds, worker CPU seconds) of the run on `workers` local workers."""
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=':0', silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        client.run(warm, files, settings)
        cpu = cpu_seconds(client)
        start = time.perf_counter()
        tally = run_montecarlo(client, files, settings, seed)
        return tally, time.perf_counter() - start, cpu_seconds(client) - cpu


def tally_digest(chunks: list) -> str:
    """sha256 of every chunk's index, rows, counts and counters, in chunk order."""
    h = hashlib.sha256()
    for chunk, rows, counts, counters in sorted(chunks):
        h.update(np.array([chunk, *counters], np.int64).tobytes())
        h.update(np.asarray(rows, np.int64).tobytes())
        h.update(np.asarray(counts, np.int64).tobytes())
    return h.hexdigest()


def measure_in_process(tree: Path, files: LibraryFiles, settings: MonteCarloSettings,
                       seed: int) -> dict:
    """The workload run by the code of `tree` (this checkout, through the editable installs,
    or the baseline's worktree, through PYTHONPATH) in one subprocess: CPU seconds, chunks."""
    module = 'mi_lab.montecarlo' if tree.resolve() == ROOT else 'mi_planner.montecarlo'
    return run_in_tree(tree, _RUN_CODE, [module, str(settings.decisions),
                                         str(settings.chunk_decisions), str(seed),
                                         files.library, files.connections])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--decisions', type=int, default=2000)
    parser.add_argument('--seed', type=int, default=999)
    parser.add_argument('--chunk-decisions', type=int,
                        default=MonteCarloSettings().chunk_decisions)
    parser.add_argument('--baseline-tree', type=Path, default=Path('/tmp/mi-e69cac5'),
                        help=f'git worktree of {BASELINE} (added when missing)')
    parser.add_argument('--no-dask', action='store_true',
                        help='only the comparison with the baseline (no 1- and 2-worker runs)')
    args = parser.parse_args()
    files = LibraryFiles(str(DEFAULT_LIBRARY), str(DEFAULT_CONNECTIONS))
    settings = MonteCarloSettings(decisions=args.decisions, chunk_decisions=args.chunk_decisions)
    print(f'workload: {args.decisions} re-planning decisions from seed {args.seed}, '
          f'{settings.chunks} chunks; full connection library {DEFAULT_CONNECTIONS}')
    print(f'load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores')
    dask_chunks = None
    if not args.no_dask:
        rates, tallies, cpu_rates = {}, {}, {}
        for workers in (1, 2):
            tally, elapsed, cpu = measure(workers, files, settings, args.seed)
            rates[workers], tallies[workers] = tally.decisions / elapsed, tally
            cpu_rates[workers] = tally.decisions / cpu
            c = tally.counters
            print(f'{workers} worker{"s" if workers > 1 else " "}: {elapsed:6.1f} s, '
                  f'{rates[workers]:6.1f} decisions/s, {cpu_rates[workers]:6.1f} per CPU s '
                  f'({c["interrupted"]} interrupted, {c["from_trim"]} from trims, '
                  f'{c["failed"]} failed; {c["flights"]} fields)')
        same = (np.array_equal(tallies[1].utility, tallies[2].utility)
                and tallies[1].counters == tallies[2].counters)
        minutes = PAPER_DECISIONS / rates[2] / 60
        verdict = 'met' if minutes <= TARGET_MINUTES else 'MISSED'
        idle = PAPER_DECISIONS / (2 * cpu_rates[2]) / 60
        print(f'speed-up 1 -> 2 workers: {rates[2] / rates[1]:.2f}x')
        print(f'projected {PAPER_DECISIONS} decisions on 2 workers: {minutes:.1f} min '
              f'(target <= {TARGET_MINUTES:.0f} min: {verdict}); from the CPU seconds, on an '
              f'idle machine: {idle:.1f} min')
        print(f'tallies of 1 and 2 workers identical: {same}')
        dask_chunks = [[k, c.rows.tolist(), c.counts.tolist(),
                        [c.interrupted, c.from_trim, c.failed, c.flights, c.crossed]]
                       for k, c in tallies[1].chunks.items()]
    tree = baseline_tree(args.baseline_tree, BASELINE)
    rates, runs = {}, {}
    for name, where in (('this code', ROOT), (BASELINE, tree)):
        run = runs[name] = measure_in_process(where, files, settings, args.seed)
        rates[name] = run['decisions'] / run['cpu']
        print(f'{name:>9} in one process ({len(run["modules"])} modules, all from {where}): '
              f'{run["cpu"]:6.1f} CPU s, {rates[name]:6.1f} decisions per CPU s')
    digests = {tally_digest(run['chunks']) for run in runs.values()}
    if dask_chunks is not None:
        digests.add(tally_digest(dask_chunks))
    identical = len(digests) == 1
    print(f'tallies identical ({"Dask workers, " if dask_chunks else ""}this code and '
          f'{BASELINE} in one process; sha256 of rows, counts, counters): {identical} '
          f'({tally_digest(runs["this code"]["chunks"])[:12]})')
    speedup = rates['this code'] / rates[BASELINE]
    verdict = 'met' if speedup >= TARGET_SPEEDUP and identical else 'NOT met'
    print(f'speed-up vs {BASELINE} per CPU second: {speedup:.2f}x '
          f'(target >= {TARGET_SPEEDUP:.0f}x: {verdict})')
    print(f'load average after: {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
    main()
