"""Sec. IV.D on JSBSim beside Sec. IV.D on mi_fdm: the tables of summary.md's section "The graph's
experiment on JSBSim", with 95 % intervals (issue 17 point 3).

    python docs/results/fdm_check/compare_fields.py \\
        docs/results/fields/fields.csv docs/results/fdm_check/fields_jsbsim/fields.csv

Success rates: Wilson score intervals. Mean distance and mean position error: t-intervals of
the mean, Welch t-intervals of the difference (JSBSim - mi_fdm over the seeds both flew, as if
the runs were independent) and paired t-intervals of the per-field difference. A number agrees
when the difference interval holds 0 (the success rate: when each rate of the same seeds lies in
the other's Wilson interval). mi_fdm's figures over all its fields are shown beside (the
reported table). Prints markdown.
"""

import csv
import math
import sys
from pathlib import Path

import numpy as np
from scipy import stats

Z = stats.norm.ppf(0.975)


def read(path: Path) -> dict[tuple[int, bool], dict]:
    with open(path) as stream:
        return {(int(r['seed']), r['interruption'] == 'True'): r for r in csv.DictReader(stream)}


def wilson(successes: int, n: int) -> tuple[float, float]:
    p = successes / n
    centre = (p + Z * Z / (2 * n)) / (1 + Z * Z / n)
    half = Z * math.sqrt(p * (1 - p) / n + Z * Z / (4 * n * n)) / (1 + Z * Z / n)
    return 100 * (centre - half), 100 * (centre + half)


def welch(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """Difference of means a - b and its 95 % Welch t-interval."""
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    if va + vb == 0.0:
        return a.mean() - b.mean(), a.mean() - b.mean(), a.mean() - b.mean()
    dof = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    d, half = a.mean() - b.mean(), stats.t.ppf(0.975, dof) * math.sqrt(va + vb)
    return d, d - half, d + half


def paired(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    diff = a - b
    d = diff.mean()
    if np.all(diff == diff[0]):
        return d, d, d
    half = stats.t.ppf(0.975, len(diff) - 1) * diff.std(ddof=1) / math.sqrt(len(diff))
    return d, d - half, d + half


def column(rows: list[dict], name: str) -> np.ndarray:
    return np.array([float(r[name]) for r in rows])


def holds_zero(interval: tuple[float, float, float]) -> str:
    return 'yes' if interval[1] <= 0.0 <= interval[2] else '**no**'


def main(ours_csv: str, jsbsim_csv: str) -> None:
    ours, jsbsim = read(Path(ours_csv)), read(Path(jsbsim_csv))
    seeds = sorted({s for s, _ in jsbsim})
    all_seeds = sorted({s for s, _ in ours})
    print(f'JSBSim: {len(seeds)} fields, seeds {seeds[0]}-{seeds[-1]}; mi_fdm: '
          f'{len(all_seeds)} fields, seeds {all_seeds[0]}-{all_seeds[-1]}.\n')
    print('| mode | measure | mi_fdm, 200 fields [95 %] | mi_fdm, same seeds [95 %] | '
          'JSBSim [95 %] | JSBSim - mi_fdm (Welch) | paired per field | agree |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- |')
    for mode, label in ((True, 'with'), (False, 'without')):
        full = [ours[(s, mode)] for s in all_seeds]
        same = [ours[(s, mode)] for s in seeds]
        js = [jsbsim[(s, mode)] for s in seeds]
        ok = [[r['success'] == 'True' for r in rows] for rows in (full, same, js)]
        rates = [(100 * sum(o) / len(o), wilson(sum(o), len(o))) for o in ok]
        differ = sum(a != b for a, b in zip(ok[1], ok[2], strict=True))
        cells = [f'{p:.1f} % [{lo:.1f}, {hi:.1f}]' for p, (lo, hi) in rates]
        within = (rates[1][1][0] <= rates[2][0] <= rates[1][1][1]
                  and rates[2][1][0] <= rates[1][0] <= rates[2][1][1])
        print(f'| {label} | success | {cells[0]} | {cells[1]} | {cells[2]} | '
              f'{rates[2][0] - rates[1][0]:+.1f} points | {differ} of {len(seeds)} fields '
              f'end otherwise | {"yes" if within else "**no**"} |')
        for name, measure, unit, digits in (('distance', 'mean distance', 'm', 0),
                                            ('mean_position_error', 'mean position error',
                                             'm', 2)):
            a, b, c = (column(rows, name) for rows in (full, same, js))
            tf = stats.t.ppf(0.975, len(a) - 1) * a.std(ddof=1) / math.sqrt(len(a))
            ts = stats.t.ppf(0.975, len(b) - 1) * b.std(ddof=1) / math.sqrt(len(b))
            tj = stats.t.ppf(0.975, len(c) - 1) * c.std(ddof=1) / math.sqrt(len(c))
            w, p = welch(c, b), paired(c, b)
            f = f'.{digits}f'
            print(f'| {label} | {measure} | {a.mean():{f}} {unit} +- {tf:{f}} | '
                  f'{b.mean():{f}} {unit} +- {ts:{f}} | {c.mean():{f}} {unit} +- {tj:{f}} | '
                  f'{w[0]:+{f}} [{w[1]:+{f}}, {w[2]:+{f}}] | {p[0]:+.{digits + 1}f} '
                  f'[{p[1]:+.{digits + 1}f}, {p[2]:+.{digits + 1}f}] | '
                  f'{holds_zero(w)} / {holds_zero(p)} |')
    print()
    for mode, label in ((True, 'with'), (False, 'without')):
        changed = [(s, ours[(s, mode)], jsbsim[(s, mode)]) for s in seeds
                   if ours[(s, mode)]['reason'] != jsbsim[(s, mode)]['reason']
                   or abs(float(ours[(s, mode)]['distance'])
                          - float(jsbsim[(s, mode)]['distance'])) > 1.0]
        for s, a, b in changed:
            print(f'- {label} interruption, seed {s}: mi_fdm {a["reason"]} at '
                  f'{float(a["distance"]):.0f} m, JSBSim {b["reason"]} at '
                  f'{float(b["distance"]):.0f} m')
        err = np.abs(column([jsbsim[(s, mode)] for s in seeds], 'mean_position_error')
                     - column([ours[(s, mode)] for s in seeds], 'mean_position_error'))
        print(f'- {label} interruption: {len(changed)} of {len(seeds)} fields end otherwise '
              f'(reason, or distance by more than 1 m); per-field |difference| of the mean '
              f'position error: median {np.median(err):.3f} m, largest {err.max():.3f} m')


if __name__ == '__main__':
    main(*sys.argv[1:3])
