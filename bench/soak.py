"""Soak: a long lockstep flight of the four nodes with a bag recorder; memory and message loss.

Flies `--sim-time` seconds (default 1800 = 30 min) over one long seeded field with the paper's
obstacle density (3 circles and 4 walls per 750 m), records /aircraft/state, /controls, /plan,
/obstacles, /interruptions and /lockstep/ack with `mi bag record`, samples each node's RSS
every `--sample-period` wall seconds, and prints:
- RSS per node at the first sample after `--warm-up` sim seconds and at the end, the growth;
- per topic the bag's count against the publisher's own (~/health) count, and the state steps
  1..N missing or repeated in the bag (0 and 0: nothing lost);
whether the flown path touched an obstacle, and the wall time. Exit status 1 when a message
was lost or a node grew by more than `--rss-bound` MiB.

    .venv/bin/python bench/soak.py                      # 30 min of sim time (~40 min wall)
    .venv/bin/python bench/soak.py --sim-time 300       # 5 min
"""

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / 'tests')]

from support.flight import run_soak  # noqa: E402
from support.graph import graph_session  # noqa: E402


def _progress(sim_time: float, rss: dict[str, int]) -> None:
    print(f'  t = {sim_time:7.1f} s sim  RSS [MiB] '
          + ' '.join(f'{n} {v / 1024:.0f}' for n, v in rss.items()), flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sim-time', type=float, default=1800.0, metavar='S')
    parser.add_argument('--seed', type=int, default=5, help='field seed')
    parser.add_argument('--sample-period', type=float, default=10.0, metavar='S',
                        help='wall seconds between RSS samples')
    parser.add_argument('--warm-up', type=float, default=60.0, metavar='S',
                        help='sim seconds before the RSS baseline')
    parser.add_argument('--rss-bound', type=float, default=50.0, metavar='MIB',
                        help='allowed RSS growth per node after the warm-up')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix='mi-soak-') as tmp, \
            graph_session(Path(tmp) / 'logs') as graph:
        result = run_soak(graph, args.sim_time, Path(tmp) / 'bag', args.seed,
                          args.sample_period, progress=_progress)
    warm = min(args.warm_up, result.sim_time / 3)
    growth = result.rss_growth(warm)
    print(f'\nsim {result.sim_time:.1f} s in {result.wall_time:.0f} s wall '
          f'({result.sim_time / result.wall_time:.2f}x real time), reached x = '
          f'{result.x_north:.0f} m, touched an obstacle: {result.collided}')
    print(f'RSS [MiB] from t = {warm:g} s sim to the end:')
    for name, samples in result.rss.items():
        start = next(v for t, v in samples if t >= warm)
        print(f'  {name:10s} {start / 1024:7.1f} -> {samples[-1][1] / 1024:7.1f}  '
              f'growth {growth[name] / 1024:+.1f}  (max {max(v for _, v in samples) / 1024:.1f})')
    print('messages: topic, in the bag, published (publisher\'s count)')
    lost = result.state_steps_missing + result.state_steps_repeated
    for topic, count in sorted(result.bag_counts.items()):
        published = result.published.get(topic)
        if published is not None:
            lost += abs(published - count)
        print(f'  {topic:18s} {count:8d} {"" if published is None else published:>8}')
    print(f'  /aircraft/state steps 1..{result.final_step}: {result.state_steps_missing} '
          f'missing, {result.state_steps_repeated} repeated')
    grew = [n for n, g in growth.items() if g / 1024 > args.rss_bound]
    print(f'lost or extra messages: {lost}; nodes over the {args.rss_bound:g} MiB bound: '
          f'{grew or "none"}')
    return 1 if lost or grew else 0


if __name__ == '__main__':
    sys.exit(main())
