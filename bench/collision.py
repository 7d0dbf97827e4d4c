"""Collision-query throughput of mi_sensor.geometry on paper-like fields, against a naive loop.

    .venv/bin/python bench/collision.py [--fields 20] [--points 200000] [--bumper 5]

Per field (seed 0, 1, ...: 3 circles, 4 walls, 750 m x 400 m) it times, on the same random
points inside the corridor:
- batch: `ObstacleSet.collides` on all points at once;
- primitive: `ObstacleSet.first_collision` on 50-sample paths (25 m at 0.5 m spacing, the
  planner's per-primitive call, continuous check of the pieces between samples included);
- batched: `ObstacleSet.first_collisions` on the same paths, 20 per call (the successors of one
  search node, which start at the same place), answers equal to the per-path ones;
- naive: a per-point Python loop over the obstacles (math.hypot, a projection per wall).
The naive answers must equal the batch ones. Prints points/s and the speed-up over naive.
"""

import argparse
import math
import time

import numpy as np

from mi_sensor.field import field_from_seed
from mi_sensor.geometry import Circle


def naive_collides(obstacles, points, bumper):
    """Reference: one point and one obstacle at a time in plain Python."""
    hits = []
    for x, y in points:
        hit = False
        for o in obstacles:
            if isinstance(o, Circle):
                clearance = math.hypot(x - o.cx, y - o.cy) - o.radius
            else:
                dx, dy = o.x1 - o.x0, o.y1 - o.y0
                t = min(1.0, max(0.0, ((x - o.x0) * dx + (y - o.y0) * dy) / (dx * dx + dy * dy)))
                clearance = math.hypot(x - o.x0 - t * dx, y - o.y0 - t * dy)
            if clearance <= bumper:
                hit = True
                break
        hits.append(hit)
    return np.array(hits)


def primitive_paths(rng, count, samples=50, spacing=0.5, length=750.0, width=400.0):
    """count paths of `samples` points: straight or turning at a 49 m radius, random start."""
    start = np.column_stack([rng.uniform(0, length, count), rng.uniform(-width / 2, width / 2,
                                                                          count)])
    heading = rng.uniform(-math.pi, math.pi, count)
    curvature = rng.choice([-1 / 49.0, 0.0, 1 / 49.0], count)
    s = np.arange(samples) * spacing
    psi = heading[:, None] + curvature[:, None] * s
    step = spacing * np.stack([np.cos(psi), np.sin(psi)], axis=-1)
    return start[:, None, :] + np.cumsum(step, axis=1) - step[:, :1, :]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--fields', type=int, default=20)
    parser.add_argument('--points', type=int, default=200_000)
    parser.add_argument('--naive-points', type=int, default=20_000)
    parser.add_argument('--paths', type=int, default=2_000)
    parser.add_argument('--batch', type=int, default=20, help='paths per batched call')
    parser.add_argument('--bumper', type=float, default=5.0)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    totals = {k: [0, 0.0] for k in ('batch', 'primitive', 'batched', 'naive')}
    for seed in range(args.fields):
        field = field_from_seed(seed)
        obstacles = field.obstacle_set()
        points = np.column_stack([rng.uniform(0, field.length, args.points),
                                  rng.uniform(-field.width / 2, field.width / 2, args.points)])
        t0 = time.perf_counter()
        batch = obstacles.collides(points, args.bumper)
        totals['batch'][0] += len(points)
        totals['batch'][1] += time.perf_counter() - t0

        subset = points[:args.naive_points]
        t0 = time.perf_counter()
        naive = naive_collides(field.obstacles, subset, args.bumper)
        totals['naive'][0] += len(subset)
        totals['naive'][1] += time.perf_counter() - t0
        if not np.array_equal(naive, batch[:len(subset)]):
            raise SystemExit(f'field seed {seed}: vectorised and naive answers differ')

        paths = primitive_paths(rng, args.paths)
        # The successors of one node start together: group paths by a common start point.
        paths -= paths[:, :1] - np.repeat(paths[::args.batch, :1], args.batch, axis=0)[
            :len(paths)]
        t0 = time.perf_counter()
        single = [obstacles.first_collision(path, args.bumper) for path in paths]
        totals['primitive'][0] += paths.size // 2
        totals['primitive'][1] += time.perf_counter() - t0
        t0 = time.perf_counter()
        batched = np.concatenate([obstacles.first_collisions(paths[k:k + args.batch],
                                                             args.bumper)
                                  for k in range(0, len(paths), args.batch)])
        totals['batched'][0] += paths.size // 2
        totals['batched'][1] += time.perf_counter() - t0
        if [-1 if i is None else i for i in single] != batched.tolist():
            raise SystemExit(f'field seed {seed}: batched and per-path answers differ')

    rate = {k: n / t for k, (n, t) in totals.items()}
    print(f'{args.fields} paper-like fields (3 circles, 4 walls), bumper {args.bumper:g} m')
    print(f'batch collides ({args.points} points/call):  {rate["batch"]:14,.0f} points/s  '
          f'x{rate["batch"] / rate["naive"]:.0f} vs naive')
    calls = totals['primitive'][0] / 50
    print(f'first_collision (50-sample primitive):     {rate["primitive"]:14,.0f} points/s  '
          f'x{rate["primitive"] / rate["naive"]:.1f} vs naive, '
          f'{1e6 * totals["primitive"][1] / calls:.1f} us/call (continuous check)')
    print(f'first_collisions ({args.batch} primitives per call):  {rate["batched"]:12,.0f} '
          f'points/s  x{rate["batched"] / rate["naive"]:.1f} vs naive, '
          f'{1e6 * totals["batched"][1] / calls:.1f} us/primitive')
    print(f'naive per-point Python loop:               {rate["naive"]:14,.0f} points/s')


if __name__ == '__main__':
    main()
