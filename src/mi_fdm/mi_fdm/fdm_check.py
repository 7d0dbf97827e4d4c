"""mi_fdm beside JSBSim flying the exported Drift: trims and doublet responses (issue 17).

Trims at 16, 22 and 28 m/s level and a 45 deg banked level turn at 22 m/s (the turn rate at
which our trim banks 45 deg, 24.5 deg/s): ours from `mi_fdm.trim`, JSBSim's from the same unknowns
[alpha phi theta de da dr dT] and equations (six body accelerations, the climb rate) with
JSBSim's accelerations as the residual (`trim_jsbsim`). Within tolerance when alpha and the
elevator agree within 0.05 deg or 1 % and the throttle within 1 %.

Doublets from each model's own 22 m/s trim: elevator 2 deg, aileron 3 deg, rudder 5 deg, +A
from 0.5 to 1.0 s, -A to 1.5 s, then back to trim, 5 s in all, both through our actuator
limits and rates, 100 Hz. Per signal (alpha beta p q r phi theta) the RMS difference as % of
the range ours covers; within tolerance at <= 2 %. A signal that does not move (range below
1e-3 rad or rad/s, e.g. the lateral ones in the elevator doublet, which stay exactly 0 in ours)
is listed but not judged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from mi_fdm.atmosphere import gravity
from mi_fdm.errors import TrimError
from mi_fdm.params import DRIFT, DriftParams
from mi_fdm.simulator import Simulator, observe_state
from mi_fdm.trim import Trim, _trim_state, trim

ALTITUDE = 100.0  # [m]
TRIM_ANGLE_TOLERANCE = math.radians(0.05)  # [rad], or TRIM_RELATIVE_TOLERANCE of the value
TRIM_RELATIVE_TOLERANCE = 0.01
RMS_TOLERANCE = 2.0  # [% of range]
STILL = 1e-3  # [rad, rad/s] a signal with a smaller range is not judged
DOUBLETS = (('elevator', 0, math.radians(2.0)), ('aileron', 1, math.radians(3.0)),
            ('rudder', 2, math.radians(5.0)))
DURATION = 5.0  # [s]
DT = 0.01  # [s]
SIGNALS = ('alpha', 'beta', 'p', 'q', 'r', 'phi', 'theta')


@dataclass(frozen=True)
class TrimCase:
    """One steady flight: label, airspeed [m/s] and turn rate [rad/s]."""

    label: str
    airspeed: float
    turn_rate: float = 0.0


def banked_turn_rate(bank: float, airspeed: float, params: DriftParams = DRIFT) -> float:
    """Turn rate [rad/s] of the coordinated level turn whose mi_fdm trim banks `bank` [rad]
    (from g tan(bank) / V, corrected by the trim's own bank; secant steps to 1e-10 rad)."""
    rate = gravity(ALTITUDE) * math.tan(bank) / airspeed
    for _ in range(20):
        phi = trim(airspeed, 0.0, rate, params, ALTITUDE).phi
        if abs(phi - bank) < 1e-10:
            break
        rate *= math.tan(bank) / math.tan(phi)
    return rate


def trim_cases(params: DriftParams = DRIFT) -> tuple[TrimCase, ...]:
    """Level trims at 16, 22, 28 m/s and the 45 deg banked level turn at 22 m/s."""
    return (TrimCase('level 16 m/s', 16.0), TrimCase('level 22 m/s', 22.0),
            TrimCase('level 28 m/s', 28.0),
            TrimCase('45 deg turn 22 m/s', 22.0, banked_turn_rate(math.radians(45.0), 22.0,
                                                                   params)))


def trim_jsbsim(sim, airspeed: float, turn_rate: float = 0.0, guess: Trim | None = None,
                altitude: float = ALTITUDE) -> tuple[np.ndarray, np.ndarray]:
    """(state, controls) of a coordinated level trim of the JSBSim model of `sim`
    (a `JsbsimSimulator`): mi_fdm.trim's unknowns and equations, JSBSim's accelerations."""
    start = guess if guess is not None else trim(airspeed, 0.0, turn_rate, sim.params,
                                                 altitude)
    z0 = np.array([start.alpha, start.phi, start.theta, *start.controls])

    def residual(z: np.ndarray) -> np.ndarray:
        x = _trim_state(z, airspeed, turn_rate, altitude)
        return sim.derivative(x, z[3:7])

    solution = least_squares(residual, z0, method='lm', xtol=1e-13, ftol=1e-13, gtol=1e-13)
    if np.max(np.abs(solution.fun)) > 1e-7:
        raise TrimError(f'JSBSim trim at {airspeed} m/s not converged: residual '
                        f'{np.max(np.abs(solution.fun)):.2e}')
    z = solution.x
    return _trim_state(z, airspeed, turn_rate, altitude), z[3:7].copy()


@dataclass(frozen=True)
class TrimComparison:
    """Ours and JSBSim's trim of one case; angles [rad], throttle [-]."""

    case: TrimCase
    ours: tuple[float, float, float]  # alpha, elevator, throttle
    jsbsim: tuple[float, float, float]
    phi: tuple[float, float]  # ours, JSBSim's

    def within(self) -> tuple[bool, bool, bool]:
        """alpha and elevator within 0.05 deg or 1 %, throttle within 1 %."""
        out = []
        for k, (a, b) in enumerate(zip(self.ours, self.jsbsim, strict=True)):
            allowed = TRIM_RELATIVE_TOLERANCE * abs(a)
            if k < 2:
                allowed = max(allowed, TRIM_ANGLE_TOLERANCE)
            out.append(abs(a - b) <= allowed)
        return tuple(out)


def compare_trims(sim, params: DriftParams = DRIFT) -> list[TrimComparison]:
    """Every `trim_cases` case trimmed by mi_fdm and on JSBSim."""
    rows = []
    for case in trim_cases(params):
        ours = trim(case.airspeed, 0.0, case.turn_rate, params, ALTITUDE)
        state, controls = trim_jsbsim(sim, case.airspeed, case.turn_rate, ours)
        alpha = math.atan2(state[5], state[3])
        phi = observe_state(state).phi
        rows.append(TrimComparison(case, (ours.alpha, ours.controls[0], ours.controls[3]),
                                   (alpha, controls[0], controls[3]), (ours.phi, phi)))
    return rows


def doublet_commands(trim_controls: np.ndarray, channel: int, amplitude: float) -> np.ndarray:
    """(N, 4) commands: trim, +amplitude on `channel` 0.5-1.0 s, -amplitude to 1.5 s, trim."""
    n = int(round(DURATION / DT))
    commands = np.tile(trim_controls, (n, 1))
    t = np.arange(n) * DT
    commands[(t >= 0.5) & (t < 1.0), channel] += amplitude
    commands[(t >= 1.0) & (t < 1.5), channel] -= amplitude
    return commands


def fly_signals(sim, state: np.ndarray, controls: np.ndarray, commands: np.ndarray) -> dict:
    """Histories (N + 1,) of SIGNALS [rad, rad/s] of any simulator with Simulator's interface."""
    sim.reset(state, controls)
    rows = [observe_state(sim.state)]
    for command in commands:
        sim.step(command)
        rows.append(sim.observe())
    return {name: np.array([getattr(o, name) for o in rows]) for name in SIGNALS}


@dataclass(frozen=True)
class DoubletComparison:
    """One doublet: both histories and per signal RMS difference [% of ours' range]."""

    name: str
    times: np.ndarray
    ours: dict
    jsbsim: dict

    def rms_percent(self, signal: str) -> float | None:
        """RMS(JSBSim - ours) / range(ours) * 100, None when ours does not move."""
        a, b = self.ours[signal], self.jsbsim[signal]
        span = float(np.max(a) - np.min(a))
        if span < STILL:
            return None
        return 100.0 * float(np.sqrt(np.mean((b - a) ** 2))) / span


def compare_doublets(sim, params: DriftParams = DRIFT) -> list[DoubletComparison]:
    """Elevator, aileron and rudder doublets from each model's 22 m/s trim."""
    ours_trim = trim(22.0, params=params, altitude=ALTITUDE)
    js_state, js_controls = trim_jsbsim(sim, 22.0, 0.0, ours_trim)
    ours_sim = Simulator(params, DT)
    rows = []
    for name, channel, amplitude in DOUBLETS:
        ours = fly_signals(ours_sim, ours_trim.state, ours_trim.controls,
                           doublet_commands(ours_trim.controls, channel, amplitude))
        theirs = fly_signals(sim, js_state, js_controls,
                             doublet_commands(js_controls, channel, amplitude))
        times = np.arange(len(ours['alpha'])) * DT
        rows.append(DoubletComparison(name, times, ours, theirs))
    return rows


# --- every reference check together: `mi fdm check-references` ------------------------------

@dataclass(frozen=True)
class Check:
    """One judged comparison, a row of the results table."""

    group: str  # 'NESC', 'trim' or 'doublet'
    case: str
    signal: str
    ours: float  # the compared value (NESC: |error| at the tightest sample)
    reference: float
    difference: float  # |ours - reference|, or RMS % for doublets
    tolerance: float
    unit: str
    passed: bool


@dataclass(frozen=True)
class References:
    """All results of issue 17 points 1 and 2."""

    nesc: list  # mi_fdm.nesc.CaseResult per case
    trims: list[TrimComparison]
    doublets: list[DoubletComparison]
    checks: list[Check]


def run_references(params: DriftParams = DRIFT) -> References:
    """NESC cases 1-3, the four trims and the three doublets, with every check judged."""
    from mi_fdm import nesc
    from mi_fdm.jsbsim_backend import JsbsimSimulator

    checks: list[Check] = []
    cases = [nesc.check_case(n) for n in sorted(nesc.CASES)]
    for result in cases:
        for c in result.checks:
            unit = 'm' if c.signal == 'altitude_m' else c.signal.split('_', 1)[1].replace('_', '/')
            checks.append(Check('NESC', f'{c.case} {result.case.title}', c.signal.split('_')[0],
                                c.error, 0.0, c.error, c.tolerance, unit, c.passed))
    sim = JsbsimSimulator(params, DT)
    trims = compare_trims(sim, params)
    for row in trims:
        for name, a, b, ok in zip(('alpha', 'elevator', 'throttle'), row.ours, row.jsbsim,
                                  row.within(), strict=True):
            angle = name != 'throttle'
            scale = math.degrees(1.0) if angle else 1.0
            allowed = TRIM_RELATIVE_TOLERANCE * abs(a)
            if angle:
                allowed = max(allowed, TRIM_ANGLE_TOLERANCE)
            checks.append(Check('trim', row.case.label, name, a * scale, b * scale,
                                abs(a - b) * scale, allowed * scale, 'deg' if angle else '-',
                                bool(ok)))
    doublets = compare_doublets(sim, params)
    for d in doublets:
        for signal in SIGNALS:
            value = d.rms_percent(signal)
            if value is not None:
                checks.append(Check('doublet', d.name, signal, value, 0.0, value,
                                    RMS_TOLERANCE, '% of range', value <= RMS_TOLERANCE))
    return References(cases, trims, doublets, checks)


def print_references(refs: References) -> None:
    """The tables of `run_references` on stdout, then `references: N of M within tolerance`."""
    print('NASA NESC check cases (NASA/TM-2015-218675), ours vs the mean of the tools, 30 s')
    print(f'{"case":30} {"signal":9} {"max |err|":>11} {"|err| tight":>11} {"tol there":>11}'
          f' {"at t":>6}  result')
    for result in refs.nesc:
        for c in result.checks:
            print(f'{str(c.case) + " " + result.case.title:30} {c.signal:9} {c.max_error:11.4g} '
                  f'{c.error:11.4g} {c.tolerance:11.4g} {c.worst_time:6.1f}  '
                  f'{"PASS" if c.passed else "FAIL"}')
    print('\ntrims, mi_fdm vs JSBSim (exported Drift): alpha [deg], elevator [deg], throttle [-]')
    print(f'{"case":20} {"alpha ours":>11} {"JSBSim":>9} {"de ours":>9} {"JSBSim":>9} '
          f'{"dT ours":>9} {"JSBSim":>9}  result')
    for row in refs.trims:
        a, e, t = row.ours
        ja, je, jt = row.jsbsim
        print(f'{row.case.label:20} {math.degrees(a):11.4f} {math.degrees(ja):9.4f} '
              f'{math.degrees(e):9.4f} {math.degrees(je):9.4f} {t:9.5f} {jt:9.5f}  '
              f'{"PASS" if all(row.within()) else "FAIL"}')
    print('\ndoublets from the 22 m/s trim, RMS(JSBSim - mi_fdm) as % of the range, 5 s')
    print(f'{"doublet":9} ' + ' '.join(f'{s:>7}' for s in SIGNALS))
    for d in refs.doublets:
        cells = [d.rms_percent(s) for s in SIGNALS]
        print(f'{d.name:9} ' + ' '.join('      -' if v is None else f'{v:7.3f}' for v in cells))
    passed = sum(c.passed for c in refs.checks)
    print(f'references: {passed} of {len(refs.checks)} within tolerance')


# summary.md's section of the graph's Sec. IV.D experiment flown on JSBSim (issue 17 point 3):
# written by hand from docs/results/fdm_check/compare_fields.py, kept when the checks rewrite it.
GRAPH_SECTION = "## The graph's experiment on JSBSim"


def _kept_section(path) -> str:
    """GRAPH_SECTION to the end of an existing summary.md at `path`, or ''."""
    try:
        text = path.read_text()
    except OSError:
        return ''
    start = text.find('\n' + GRAPH_SECTION)
    return '' if start < 0 else '\n' + text[start:].strip('\n') + '\n'


def write_references(refs: References, directory, overwrite: bool = False) -> None:
    """summary.md, fdm_check.csv and the overlay PNGs into `directory` (atomic writes)."""
    import csv
    import io
    from pathlib import Path

    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from mi_common.fileio import atomic_write, write_png

    out = Path(directory)
    text = io.StringIO()
    writer = csv.writer(text, lineterminator='\n')
    writer.writerow(['group', 'case', 'signal', 'ours', 'reference', 'difference', 'tolerance',
                     'unit', 'passed'])
    for c in refs.checks:
        writer.writerow([c.group, c.case, c.signal, f'{c.ours:.6g}', f'{c.reference:.6g}',
                         f'{c.difference:.6g}', f'{c.tolerance:.6g}', c.unit, int(c.passed)])
    atomic_write(out / 'fdm_check.csv', lambda f: f.write(text.getvalue().encode()), overwrite)
    summary = _summary(refs) + _kept_section(out / 'summary.md')
    atomic_write(out / 'summary.md', lambda f: f.write(summary.encode()), overwrite)

    deg = math.degrees(1.0)
    for result in refs.nesc:
        fig, axes = plt.subplots(1, 4, figsize=(18, 4))
        t = result.reference.times
        panels = (('altitude_m', ('altitude_m',), 'altitude [m]'),
                  ('angles', ('phi_deg', 'theta_deg', 'psi_deg'), 'Euler angles [deg]'),
                  ('rates', ('p_deg_s', 'q_deg_s', 'r_deg_s'), 'inertial body rates [deg/s]'))
        for ax, (_, names, label) in zip(axes[:3], panels, strict=True):
            for k, name in enumerate(names):
                values = result.reference.values[name]
                for row in values:
                    ax.plot(t, row, f'C{k}.', ms=3, alpha=0.5)
                ax.plot(t, result.ours[name], f'C{k}-', lw=1, label=name.split('_')[0])
            ax.set(xlabel='t [s]', ylabel=label)
            if len(names) > 1:
                ax.legend(loc='best')
        ax = axes[3]
        for k, name in enumerate(result.mean):
            error = result.ours[name] - result.mean[name]
            if name in ('phi_deg', 'theta_deg', 'psi_deg'):
                error = (error + 180.0) % 360.0 - 180.0
            ax.plot(t, np.abs(error) / result.tolerance[name], f'C{k}', lw=1,
                    label=name.split('_')[0])
        ax.axhline(1.0, color='k', lw=0.8)
        ax.set(xlabel='t [s]', ylabel='|ours - mean of tools| / tolerance', ylim=(0, 1.2))
        ax.legend(loc='upper left', fontsize=7, ncol=2)
        fig.suptitle(f'NESC case {result.case.number}, {result.case.title}: lines mi_fdm, '
                     'dots the published tools')
        write_png(fig, out / f'nesc_case_{result.case.number}.png', overwrite, dpi=90)
    for d in refs.doublets:
        fig, axes = plt.subplots(2, 4, figsize=(14, 6))
        for ax, signal in zip(axes.flat, SIGNALS, strict=False):
            ax.plot(d.times, d.ours[signal] * deg, 'C0-', lw=1.5, label='mi_fdm')
            ax.plot(d.times, d.jsbsim[signal] * deg, 'C1--', lw=1.2, label='JSBSim')
            unit = 'deg/s' if signal in ('p', 'q', 'r') else 'deg'
            value = d.rms_percent(signal)
            note = 'still' if value is None else f'RMS {value:.2f} % of range'
            ax.set(xlabel='t [s]', ylabel=f'{signal} [{unit}]', title=note)
        axes.flat[0].legend(loc='best')
        axes.flat[-1].axis('off')
        fig.suptitle(f'{d.name} doublet from the 22 m/s trim: mi_fdm and JSBSim (exported Drift)')
        write_png(fig, out / f'doublet_{d.name}.png', overwrite, dpi=90)


def _summary(refs: References) -> str:
    passed = sum(c.passed for c in refs.checks)
    lines = [
        '# mi_fdm against references: NASA NESC check cases and JSBSim (issue 17)',
        '',
        'Command: `mi fdm check-references --output docs/results/fdm_check --overwrite` '
        '(about 20 s on the shared 2-core machine). The checks, one per row of `fdm_check.csv`:',
        f'**{passed} of {len(refs.checks)} within tolerance**.',
        '',
        '## NASA NESC atmospheric check cases 1-3 (NASA/TM-2015-218675)',
        '',
        'Our rigid-body kernel (`mi_fdm.model.rigid_body_derivative`, RK4 0.01 s) with each '
        "case's mass, inertia and damping, beside the mean of the published tools (extracts "
        'and source: `src/mi_fdm/mi_fdm/data/nesc/README.md`). Tolerance per sample from flat '
        'non-rotating Earth vs WGS-84 rotating with J2 (derivation: `mi_fdm/nesc.py`): the '
        "tools' NED frame turns at the Earth rate (0.125 deg in 30 s, times 1/cos theta for "
        'phi and psi), their rates carry the Earth rate (0.0042 deg/s) through the damping, '
        'gravity differs by 0.026 m/s^2 (11.9 m of fall in 30 s), plus the tools\' own spread. '
        'Shown: the largest |error| over 30 s, and the error and tolerance at the sample where '
        'error / tolerance is largest.',
        '',
        '| case | signal | max abs error | error at tightest sample | tolerance there | t [s] '
        '| result |',
        '| --- | --- | --- | --- | --- | --- | --- |',
    ]
    for result in refs.nesc:
        for c in result.checks:
            lines.append(f'| {c.case} {result.case.title} | {c.signal} | {c.max_error:.4g} | '
                         f'{c.error:.4g} | {c.tolerance:.4g} | {c.worst_time:.1f} | '
                         f'{"pass" if c.passed else "FAIL"} |')
    lines += [
        '',
        'Case 1 shows the Earth rate alone: the tools\' roll angle of a body that does not turn '
        'in inertial space is -omega_e t, ours 0; and ours falls 11.9 m further in 30 s, which '
        'the gravity difference (ISA inverse-square g0 against J2 gravitation less the '
        "centrifugal term) accounts for in full. In case 2 four of the five tools' roll angles "
        'sit 0.125 deg from ours at 30 s, the Earth-rate turn again; the fifth (tool 02) '
        'differs from the others by 3.7 deg, and the mean carries a fifth of it.',
        '',
        '## JSBSim flying the exported Drift',
        '',
        '`mi fdm export-jsbsim DIR` writes `DIR/aircraft/mi_drift/mi_drift.xml` from '
        '`DriftParams` (the same coefficient build-up as JSBSim functions, stall blend, b/2V and '
        'c/2V rate terms, thrust T/W m g0 rho/rho0 as an external body force) and a planet file '
        "that makes JSBSim's Earth ours: a non-rotating sphere of ISA's radius with gravity "
        "g0 (R/(R+h))^2; JSBSim's 1976 standard atmosphere equals our ISA below 11 km. JSBSim "
        'integrates with Adams-Bashforth 3 at 1 ms; ours is RK4 at 10 ms.',
        '',
        '### Trims (JSBSim trimmed with our unknowns and equations, its accelerations as '
        'residual); tolerance 0.05 deg or 1 % for alpha and elevator, 1 % for throttle',
        '',
        '| case | alpha ours [deg] | alpha JSBSim | elevator ours [deg] | elevator JSBSim | '
        'throttle ours | throttle JSBSim | result |',
        '| --- | --- | --- | --- | --- | --- | --- | --- |',
    ]
    for row in refs.trims:
        a, e, t = row.ours
        ja, je, jt = row.jsbsim
        lines.append(f'| {row.case.label} | {math.degrees(a):.4f} | {math.degrees(ja):.4f} | '
                     f'{math.degrees(e):.4f} | {math.degrees(je):.4f} | {t:.5f} | {jt:.5f} | '
                     f'{"pass" if all(row.within()) else "FAIL"} |')
    lines += [
        '',
        '### Doublets from the 22 m/s trim, 5 s: RMS(JSBSim - mi_fdm) as % of the range of '
        'ours (target <= 2 %; "-": the signal does not move, not judged)',
        '',
        '| doublet | ' + ' | '.join(SIGNALS) + ' |',
        '| --- | ' + ' | '.join('---' for _ in SIGNALS) + ' |',
    ]
    for d in refs.doublets:
        cells = [d.rms_percent(s) for s in SIGNALS]
        lines.append(f'| {d.name} | ' + ' | '.join('-' if v is None else f'{v:.3f}'
                                                   for v in cells) + ' |')
    lines += [
        '',
        'Figures: `nesc_case_1.png` .. `nesc_case_3.png`, `doublet_elevator.png`, '
        '`doublet_aileron.png`, `doublet_rudder.png`.',
        '',
    ]
    return '\n'.join(lines)
