"""Benchmark of the eq. 1 naive connection search: cKDTree index versus brute-force NumPy.

Runs on the default primitive library (src/mi_planner/mi_planner/data/library.npz) when it
exists, else (or with --synthetic) on a kinematic synthetic library of the paper's size (11 trims,
255 maneuvers, 0.1 s samples, 2-8 s long; tests/support/connections_fixtures.py). Prints how many
connections each threshold gives (counted without a search), then times the pair search of both
methods on the same data, checks that they find the same set of pairs with the same t_ab, and
prints times, the speed-up, the full search time (splices and sorting included), the connection
count and memory, and then the two methods' times at tighter thresholds (--sweep), which show how
the index's advantage grows as fewer pairs connect. With --sources N the brute force runs on N
random source samples only and its time is extrapolated linearly to all samples (said in the
output).

Weights: measured by closed-loop settling (mi_controller, default) or the test stand-in settling
times (--weights stand-in). The default stride is 4: at stride 1 the measured weights connect
about 64 % of all sample pairs of the default library (about 183 million connections).

With --bound (issue 15 point 5) it measures instead the search against its real limit, writing
its output: on each library present (gentle, src/mi_planner/mi_planner/data/library.npz, and
agile, library_agile.npz, each with the weights stored in its connection library), at
--bound-stride (default 1), the CPU time of `streamed_pairs` (user and system; one pass that
writes the p -> q pairs as it finds them, then the q -> p half copied; the memory beyond the
result is O(samples)) beside
the CPU time to allocate and fill arrays of the same size and dtypes in memory (source and
target int64, t_ab float64; in a fresh process, so on fresh pages as the search's), pairs per
second of both, their ratio (target <= 2) and the
process's peak RSS (target <= 8 GB). It first checks at stride 10 that `streamed_pairs` finds
the same pairs with the same t_ab as `indexed_pairs`.

    .venv/bin/python bench/connections.py [--synthetic] [--weights measured|stand-in]
        [--threshold S] [--stride K] [--sources N] [--sweep S S ...]
    .venv/bin/python bench/connections.py --bound [--bound-stride 1]
"""

import argparse
import resource
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tests'))  # the synthetic library lives with the test support

from support.connections_fixtures import make_library, stand_in_settle  # noqa: E402

from mi_lab.connection_search import (  # noqa: E402
    brute_force_pairs,
    connection_counts,
    find_connections,
    indexed_pairs,
    sample_points,
    streamed_pairs,
)
from mi_lab.weights import measure_weights  # noqa: E402
from mi_planner.connections import (  # noqa: E402
    MAX_CONNECTIONS,
    ROW_BYTES,
    ConnectionLibrary,
    ConnectionSettings,
    load_connections,
)
from mi_planner.library import (  # noqa: E402
    AGILE_CONNECTIONS,
    AGILE_LIBRARY,
    DEFAULT_CONNECTIONS,
    load_library,
)

DEFAULT_LIBRARY = ROOT / 'src' / 'mi_planner' / 'mi_planner' / 'data' / 'library.npz'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--library', type=Path, default=DEFAULT_LIBRARY)
    parser.add_argument('--synthetic', action='store_true',
                        help='use the synthetic library even when --library exists')
    parser.add_argument('--weights', choices=('measured', 'stand-in'), default='measured',
                        help='closed-loop settling of mi_controller (default) or the test '
                             'stand-in settling times')
    parser.add_argument('--repeat', type=int, default=3,
                        help='best of this many runs of each timed search')
    parser.add_argument('--threshold', type=float, default=2.5)
    parser.add_argument('--stride', type=int, default=4)
    parser.add_argument('--literal', action='store_true')
    parser.add_argument('--sources', type=int, default=0,
                        help='brute force on this many random source samples (0: all)')
    parser.add_argument('--max-connections', type=int, default=MAX_CONNECTIONS)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--sweep', type=float, nargs='*', default=[1.0, 0.5, 0.25, 0.1],
                        help='thresholds [s] at which to time both pair searches again')
    parser.add_argument('--bound', action='store_true',
                        help='the streamed search against the time to write its output')
    parser.add_argument('--bound-stride', type=int, default=1)
    args = parser.parse_args()
    if args.bound:
        return _bound(args)

    if args.library.is_file() and not args.synthetic:
        library = load_library(args.library)
        what = f'primitive library {args.library}'
    else:
        library = make_library(trims=11, maneuvers=255, sample_period=0.1,
                               duration=(2.0, 8.0), seed=args.seed)
        what = 'synthetic kinematic library'
    samples = sum(m.samples for m in library.maneuvers)
    print(f'{what}: {len(library.trims)} trims, {len(library.maneuvers)} maneuvers, '
          f'{samples} samples every {library.sample_period:g} s')
    if args.weights == 'measured':
        weights = measure_weights()
    else:
        weights = measure_weights(stand_in_settle, source='test stand-in',
                                  criterion='stand-in settling times, not a measurement')
    print(f'weights ({weights.source}): w = ' + ' '.join(f'{v:.3f}' for v in weights.w))
    settings = ConnectionSettings(threshold=args.threshold, stride=args.stride,
                                  literal=args.literal)
    thresholds = np.array([0.05, 0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 2.5])
    for stride in sorted({1, settings.stride}):
        counts = connection_counts(sample_points(library, stride), weights, thresholds,
                                   settings.literal)
        print(f'connections at stride {stride}: ' + ', '.join(
            f'{t:g} s: {c}' for t, c in zip(thresholds, counts, strict=True)))
    points = sample_points(library, settings.stride)
    print(f'search: t_ab < {settings.threshold:g} s, stride {settings.stride} '
          f'({len(points)} candidate samples), psi '
          f'{"literal" if settings.literal else "as symmetry"}')

    rss_before = _peak_rss()
    def full() -> ConnectionLibrary:
        return find_connections(library, weights, settings,
                                max_connections=args.max_connections)

    t_full = _best(args.repeat, full)
    connections = full()
    rss_peak = _peak_rss()
    t_index = _best(args.repeat, lambda: indexed_pairs(points, weights, settings))
    indexed = indexed_pairs(points, weights, settings)

    rng = np.random.default_rng(args.seed)
    sources = None
    if 0 < args.sources < len(points):
        sources = np.sort(rng.choice(len(points), args.sources, replace=False))
    t_brute = _best(args.repeat,
                    lambda: brute_force_pairs(points, weights, settings, sources=sources))
    brute = brute_force_pairs(points, weights, settings, sources=sources)

    keys_index = indexed.keys(points)
    if sources is not None:
        chosen = np.zeros(len(points), bool)
        chosen[sources] = True
        keep = chosen[indexed.source]
        keys_index, t_index_ab = keys_index[keep], indexed.t_ab[keep]
    else:
        t_index_ab = indexed.t_ab
    keys_brute = brute.keys(points)
    order_i, order_b = np.argsort(keys_index), np.argsort(keys_brute)
    assert np.array_equal(keys_index[order_i], keys_brute[order_b]), 'pair sets differ'
    assert np.array_equal(t_index_ab[order_i], brute.t_ab[order_b]), 't_ab differ'
    scale = 1.0 if sources is None else len(points) / len(sources)
    if sources is None:
        print(f'brute force on all {len(points)} source samples: same {len(brute)} pairs, '
              f'same t_ab')
    else:
        print(f'brute force on {len(sources)} random source samples: same {len(brute)} '
              f'pairs and t_ab as the index; its time x {scale:.2f} (linear extrapolation)')
    assert len(connections) == len(indexed)

    print(f'pair search, cKDTree:          {t_index:8.3f} s (best of {args.repeat})')
    print(f'pair search, brute-force NumPy:{t_brute * scale:8.3f} s (best of {args.repeat}'
          + (')' if sources is None else ', extrapolated)'))
    print(f'speed-up:                      {t_brute * scale / t_index:8.1f} x')
    print(f'full search (count bound, pairs, splices, sort): {t_full:.3f} s (best of '
          f'{args.repeat}) -> {len(connections)} connections (paper: 339,969 with 255 '
          'maneuvers)')
    print(f'memory: {len(connections) * ROW_BYTES / 1e6:.1f} MB stored ({ROW_BYTES} B per '
          f'connection); process peak RSS {rss_before / 1e6:.0f} MB before the search, '
          f'{rss_peak / 1e6:.0f} MB after')
    if args.sweep and sources is None:
        _sweep(args, points, weights, settings)
    return 0


def _sweep(args, points, weights, settings: ConnectionSettings) -> None:
    """Both pair searches at each --sweep threshold: the speed-up against the pair fraction."""
    print(f'pair search at other thresholds, stride {settings.stride} (best of {args.repeat}; '
          'same pairs checked):')
    total = len(points) ** 2
    for threshold in args.sweep:
        tighter = replace(settings, threshold=threshold)
        t_index = _best(args.repeat, lambda s=tighter: indexed_pairs(points, weights, s))
        t_brute = _best(args.repeat, lambda s=tighter: brute_force_pairs(points, weights, s))
        indexed = indexed_pairs(points, weights, tighter)
        brute = brute_force_pairs(points, weights, tighter)
        assert np.array_equal(np.sort(indexed.keys(points)), np.sort(brute.keys(points))), \
            f'pair sets differ at {threshold} s'
        print(f'  t_ab < {threshold:<5g} s: {len(indexed):>10} pairs '
              f'({100 * len(indexed) / total:5.2f} % of all), cKDTree {t_index:7.3f} s, '
              f'brute force {t_brute:7.3f} s, speed-up {t_brute / t_index:6.1f} x')


def _bound(args) -> int:
    """--bound: the streamed search beside writing its output (module docstring)."""
    libraries = [('gentle', DEFAULT_LIBRARY, DEFAULT_CONNECTIONS),
                 ('agile', AGILE_LIBRARY, AGILE_CONNECTIONS)]
    for name, library_path, connections_path in libraries:
        if not (library_path.is_file() and connections_path.is_file()):
            print(f'{name}: {library_path} or {connections_path} missing, skipped')
            continue
        library = load_library(library_path)
        stored = load_connections(connections_path, library.library_id)
        settings = replace(stored.settings, stride=10)
        check = sample_points(library, 10)
        a, b = indexed_pairs(check, stored.weights, settings), \
            streamed_pairs(check, stored.weights, settings)
        ka, kb = a.keys(check), b.keys(check)
        oa, ob = np.argsort(ka), np.argsort(kb)
        same = np.array_equal(ka[oa], kb[ob]) and np.array_equal(a.t_ab[oa], b.t_ab[ob])
        del a, b
        settings = replace(stored.settings, stride=args.bound_stride)
        points = sample_points(library, settings.stride)
        print(f'{name}: {len(points)} samples at stride {settings.stride}, t_ab < '
              f'{settings.threshold:g} s, weights of {connections_path.name}; streamed = '
              f'indexed at stride 10 (pairs and t_ab): {same}')
        # the output's size, counted beforehand (t_ab at the threshold counted in: an upper bound)
        expected = int(connection_counts(points, stored.weights,
                                         np.array([settings.threshold]))[0])
        here = _fill([(np.int64, expected), (np.int64, expected), (np.float64, expected)])
        before = resource.getrusage(resource.RUSAGE_SELF)
        pairs = streamed_pairs(points, stored.weights, settings)
        after = resource.getrusage(resource.RUSAGE_SELF)
        user, system = after.ru_utime - before.ru_utime, after.ru_stime - before.ru_stime
        search = user + system
        count, peak = len(pairs), _peak_rss()

        sizes = [(a.dtype, len(a)) for a in (pairs.source, pairs.target, pairs.t_ab)]
        del pairs
        write = _write_time(sizes)
        total = len(points) * (len(points) - 1)
        print(f'  search {search:7.2f} CPU s (user {user:.2f}, system {system:.2f}: the '
              f'kernel faulting the output\'s pages in) for {count} directed pairs '
              f'({100 * count / total:.1f} % of all, {count / search / 1e6:6.1f} M pairs/s); '
              'writing the same arrays '
              f'({sum(np.dtype(d).itemsize * n for d, n in sizes) / 1e9:.2f} GB: allocate and '
              f'fill) {write:6.2f} CPU s ({count / write / 1e6:6.1f} M pairs/s)')
        print(f'  the same arrays allocated and filled in this process just before the search: '
              f'{here:6.2f} CPU s ({count / here / 1e6:6.1f} M pairs/s)')
        ratio = search / min(write, here)
        print(f'  search / write bound (the faster of the two): {ratio:.2f}x (target <= 2x: '
              f'{"met" if ratio <= 2 else "NOT met"}); against this process\'s: '
              f'{search / here:.2f}x; peak RSS {peak / 1e9:.2f} GB '
              f'(target <= 8 GB: {"met" if peak <= 8e9 else "NOT met"})')
    return 0


_WRITE_CODE = """
import sys, time
import numpy as np
sizes = [(s.split(':')[0], int(s.split(':')[1])) for s in sys.argv[1:]]
start = time.process_time()
arrays = [np.empty(n, dtype) for dtype, n in sizes]
for array in arrays:
    array.fill(1)
print(time.process_time() - start)
"""


def _fill(sizes: list) -> float:
    """CPU seconds to allocate and fill arrays of (dtype, length) here (then freed)."""
    start = time.process_time()
    arrays = [np.empty(n, dtype) for dtype, n in sizes]
    for array in arrays:
        array.fill(1)
    return time.process_time() - start


def _write_time(sizes: list) -> float:
    """CPU seconds to allocate and fill arrays of (dtype, length) in a fresh process (fresh
    pages, as the search's output gets them)."""
    done = subprocess.run([sys.executable, '-c', _WRITE_CODE,
                           *(f'{np.dtype(d).name}:{n}' for d, n in sizes)],
                          check=True, capture_output=True, text=True)
    return float(done.stdout.strip())


def _best(repeat: int, run) -> float:
    times = []
    for _ in range(max(1, repeat)):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)


def _peak_rss() -> int:
    """Peak resident set size of this process so far [bytes] (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


if __name__ == '__main__':
    sys.exit(main())
