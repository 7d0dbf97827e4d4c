"""How aggressive a primitive library is: the figures of `mi library info` (issue 13, point 4).

Computed from what the library file stores (eq. 1 states, positions and controls of each sample,
flown on the FDM), the load factor through the flight model: the sample's 13-state is rebuilt
(altitude = the build altitude of `info` minus the relative climb) and the normal load factor is
minus the body-z aerodynamic force over m g0, with the controls the tracker commanded at that
sample (the servos lag them by at most 8.7 rad/s x 0.01 s), through the CasADi twin of the
model. The re-fly errors come from the build report beside the library file
(`<stem>_build.csv`, columns refly_mean_m, refly_max_m).
Angles in degrees, rates in deg/s, times in s, errors in m.
"""

import csv
import io
import math
from pathlib import Path

import numpy as np

from mi_common.frames import euler_to_quat
from mi_fdm.params import DRIFT, DriftParams
from mi_planner.library import KIND_FIGHTER, Library, Maneuver

INFO_KEYS = ('trims', 'maneuvers', 'bfms', 'samples', 'reversal180_s', 'peak_load_factor',
             'peak_roll_rate_dps', 'peak_bank_deg', 'alpha_span_deg', 'frac_aggressive',
             'refly_mean_m', 'refly_max_m', 'duration_median_s')
AGGRESSIVE_BANK = math.radians(60.0)  # a maneuver is aggressive past this bank [rad] ...
AGGRESSIVE_LOAD = 2.0  # ... or this load factor [g]
REVERSAL_TOLERANCE = math.radians(10.0)  # a 180 deg heading change within this [rad]
DEFAULT_ALTITUDE = 150.0  # [m] build altitude when the library's info does not say


def load_factor_function(params: DriftParams = DRIFT):
    """n(x (13,), controls (4,)) [g] of the CasADi twin (build once, call per maneuver)."""
    from mi_fdm.symbolic_model import SymbolicDrift

    return SymbolicDrift(params).functions()[1]


def load_factor(maneuver: Maneuver, altitude: float = DEFAULT_ALTITUDE,
                params: DriftParams = DRIFT, function=None) -> np.ndarray:
    """Normal load factor [g] at each sample of `maneuver` (positive pulling up).

    Evaluated with the CasADi twin of the flight model (mi_fdm.symbolic_model, held to
    mi_fdm.model at 1e-9 by its test), all samples in one call; `function`:
    `load_factor_function(params)`, built when None."""
    alpha, beta, phi, theta, psi, u, p, q, r = maneuver.state.T
    speed = u / (np.cos(alpha) * np.cos(beta))
    x = np.zeros((maneuver.samples, 13))
    x[:, 2] = -altitude + maneuver.position[:, 2]
    x[:, 3], x[:, 4], x[:, 5] = u, speed * np.sin(beta), speed * np.sin(alpha) * np.cos(beta)
    x[:, 6:10] = [euler_to_quat(a, b, c) for a, b, c in zip(phi, theta, psi, strict=True)]
    x[:, 10], x[:, 11], x[:, 12] = p, q, r
    n = function or load_factor_function(params)
    return np.asarray(n.map(maneuver.samples)(x.T, maneuver.controls.T)).ravel()


def build_report_path(library_path: Path) -> Path:
    """The build's per-design report beside a library file: library.npz -> library_build.csv."""
    library_path = Path(library_path)
    return library_path.with_name(f'{library_path.stem}_build.csv')


def refly_errors(library_path: Path) -> tuple[float, float]:
    """(mean of the kept maneuvers' mean re-fly error, max of their max) [m]; NaN without a
    report."""
    path = build_report_path(library_path)
    if not path.is_file():
        return math.nan, math.nan
    with path.open(newline='') as f:
        rows = [r for r in csv.DictReader(f) if r.get('kept') in ('1', 'True')]
    if not rows:
        return math.nan, math.nan
    return (float(np.mean([float(r['refly_mean_m']) for r in rows])),
            float(np.max([float(r['refly_max_m']) for r in rows])))


def library_figures(lib: Library, library_path: Path | None = None,
                    params: DriftParams = DRIFT) -> dict:
    """The `INFO_KEYS` figures of a library, as plain floats and ints (JSON-ready)."""
    altitude = float(lib.info.get('altitude', DEFAULT_ALTITUDE))
    states = np.vstack([m.state for m in lib.maneuvers])
    n = load_factor_function(params)
    peak_n = np.array([load_factor(m, altitude, params, n).max() for m in lib.maneuvers])
    peak_bank = np.array([np.abs(m.state[:, 2]).max() for m in lib.maneuvers])
    turned = np.array([abs(m.heading[-1] - m.heading[0]) for m in lib.maneuvers])
    reversals = [m.duration for m, h in zip(lib.maneuvers, turned, strict=True)
                 if abs(h - math.pi) <= REVERSAL_TOLERANCE]
    aggressive = (peak_bank >= AGGRESSIVE_BANK - 1e-9) | (peak_n >= AGGRESSIVE_LOAD)
    mean_error, max_error = refly_errors(library_path) if library_path else (math.nan, math.nan)
    return {
        'trims': len(lib.trims),
        'maneuvers': len(lib.maneuvers),
        'bfms': sum(m.kind == KIND_FIGHTER for m in lib.maneuvers),
        'samples': int(len(states)),
        'reversal180_s': float(min(reversals)) if reversals else None,
        'peak_load_factor': float(peak_n.max()),
        'peak_roll_rate_dps': float(np.degrees(np.abs(states[:, 6]).max())),
        'peak_bank_deg': float(np.degrees(peak_bank.max())),
        'alpha_span_deg': float(np.degrees(states[:, 0].max() - states[:, 0].min())),
        'frac_aggressive': float(np.mean(aggressive)),
        'refly_mean_m': None if math.isnan(mean_error) else mean_error,
        'refly_max_m': None if math.isnan(max_error) else max_error,
        'duration_median_s': float(np.median([m.duration for m in lib.maneuvers])),
    }


def figures_table(columns: dict[str, dict]) -> list[str]:
    """The figures of several libraries side by side, one line per key."""
    names = list(columns)
    width = max(12, *(len(n) for n in names))
    lines = [f'{"":20s}' + ''.join(f'{n:>{width}s}' for n in names)]
    for key in INFO_KEYS:
        cells = []
        for name in names:
            value = columns[name][key]
            if value is None:
                cells.append(f'{"-":>{width}s}')
            elif isinstance(value, int):
                cells.append(f'{value:>{width}d}')
            else:
                cells.append(f'{value:>{width}.3g}' if abs(value) < 1 else
                             f'{value:>{width}.2f}')
        lines.append(f'{key:20s}' + ''.join(cells))
    return lines


def agile_report_csv(reports) -> str:
    """<library>_build.csv of the agile build: per design kept, reason, IPOPT's status and
    iterations, solve CPU [s], optimal time [s], stored duration [s], re-fly errors [m]."""
    table = io.StringIO()
    writer = csv.writer(table)
    writer.writerow(['name', 'kept', 'reason', 'ipopt_status', 'iterations', 'solve_cpu_s',
                     'optimal_time_s', 'duration_s', 'refly_mean_m', 'refly_max_m'])
    writer.writerows([r.name, int(r.kept), r.reason, r.ipopt_status, r.iterations,
                      f'{r.solve_seconds:.2f}', f'{r.optimal_time:.3f}', f'{r.duration:.2f}',
                      f'{r.refly_mean_error:.3f}', f'{r.refly_max_error:.3f}'] for r in reports)
    return table.getvalue()


def build_agile_files(out: Path, report_path: Path, cache: Path, workers: int = 2,
                      overwrite: bool = False, progress=None) -> list[str]:
    """`mi library build --kind agile`: build (or resume) the agile library, save it and its
    report; the summary lines (counts, the dropped designs and failed solves, wall time)."""
    import time

    from mi_common.fileio import atomic_write
    from mi_lab.agile_builder import build_agile_library
    from mi_planner.library import save_library

    started = time.monotonic()
    library, reports = build_agile_library(cache, workers=workers, progress=progress)
    save_library(out, library, overwrite=overwrite)
    text = agile_report_csv(reports)
    atomic_write(report_path, lambda f: f.write(text.encode()), overwrite=True)
    dropped = [r for r in reports if not r.kept]
    failed = [r for r in dropped if r.reason.startswith('solve failed')]
    missing = [r for r in dropped if r.reason.startswith('not built')]
    kept = [r for r in reports if r.kept]
    lines = [f'wrote {out}: {len(library.trims)} trims, {len(library.maneuvers)} maneuvers '
             f'({len(dropped)} of {len(reports)} designs dropped, {len(failed)} of them '
             f'failed solves) in {time.monotonic() - started:.0f} s',
             f're-fly position error over kept maneuvers: mean '
             f'{np.mean([r.refly_mean_error for r in kept]):.2f} m, worst '
             f'{max(r.refly_max_error for r in kept):.2f} m; per design in {report_path}'
             if kept else 'no maneuver kept']
    if missing:
        lines.append(f'{len(missing)} designs not built yet (build stopped early): rerun '
                     '`mi library build --kind agile --overwrite` to finish from the cache')
    return lines + [f'  dropped {r.name}: {r.reason}' for r in dropped if r not in missing]


def plot_load_and_bank(lib: Library, path: Path, overwrite: bool = False) -> None:
    """PNG: load factor [g] and bank [deg] over time of every maneuver, aggressive ones bold."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from mi_common.fileio import write_png

    altitude = float(lib.info.get('altitude', DEFAULT_ALTITUDE))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 8), sharex=True)
    function = load_factor_function()
    for m in lib.maneuvers:
        n = load_factor(m, altitude, function=function)
        bank = np.degrees(m.state[:, 2])
        bold = n.max() >= AGGRESSIVE_LOAD or np.abs(bank).max() >= math.degrees(AGGRESSIVE_BANK)
        style = dict(lw=0.9, alpha=0.6) if bold else dict(lw=0.4, alpha=0.25, color='0.5')
        top.plot(m.time, n, **style)
        bottom.plot(m.time, bank, **style)
    for limit in lib.info.get('load_limits_g', []):
        top.axhline(limit, color='C3', ls='--', lw=1.0)
    top.set_ylabel('load factor [g]')
    bottom.set_ylabel('bank [deg]')
    bottom.set_xlabel('time from maneuver start [s]')
    top.set_title(f'{len(lib.maneuvers)} maneuvers ({lib.generator_version}); aggressive '
                  '(bank >= 60 deg or n >= 2 g) in colour, limits dashed')
    write_png(fig, path, overwrite, dpi=110)
