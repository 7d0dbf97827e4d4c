"""Build the agile primitive library: minimum-time maneuvers optimised, then flown on the FDM.

Issue 13 (paper Sec. IV.B: the Drift's library came from a minimum-time SAC agent). The trims are
the gentle library's 11 (`library_builder.LIBRARY_TRIMS`) and five aggressive ones at the edge of
the envelope (`AGILE_EXTRA_TRIMS`). The maneuvers are every ordered trim pair, flown in minimum
time, and aggressive maneuvers beyond trim pairs (90/180/270 deg reversals at the load limit,
tight 360s, wingovers, split-S, climbing and descending turns, jinks, S-turns), each solved by
`trajectory_optimization.ManeuverOptimizer` on the 6-DOF model within the actuator, stall, load
and altitude limits. Every optimum is then flown on the FDM from its start trim by the primitive
tracker (its controls as feed-forward plus the eq. 2 feedback), the end trim held until settled
(as the gentle library's), stored as flown and re-flown. A maneuver whose flown load factor (at its
stored samples, `library_figures.load_factor`) leaves the structural limits
(`OptimizerSettings.load`; the optimiser plans `load_margin` inside them) is dropped, so is one
whose re-fly error exceeds `BuilderSettings.refly_max_error`; a failed solve is reported with
IPOPT's status, and the build goes on. Results are cached per maneuver on disk (resumable) and
designs run in parallel processes.

Frames: NED, each maneuver starts at the origin with heading 0; headings are unwrapped.
"""

import hashlib
import json
import math
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from mi_common.fileio import atomic_write
from mi_common.frames import quat_to_euler
from mi_controller.reference import Reference
from mi_fdm.errors import FdmError
from mi_fdm.model import air_data
from mi_fdm.params import DRIFT, DriftParams, params_hash
from mi_fdm.trim import Trim as FdmTrim
from mi_lab.library_builder import (
    LIBRARY_TRIMS,
    BuilderSettings,
    TrimSpec,
    _fly_reference,
    _library_trim,
    _start_state,
    _to_maneuver,
    chain_reference,
    refly_error,
    rotate_reference,
    solve_trims,
)
from mi_lab.library_figures import load_factor, load_factor_function
from mi_lab.trajectory_optimization import (
    Keyframe,
    LoadLimits,
    ManeuverOptimizer,
    ManeuverProblem,
    OptimizedTrajectory,
    OptimizerSettings,
)
from mi_planner.errors import LibraryError
from mi_planner.library import KIND_MANEUVER, Library, Maneuver

GENERATOR_VERSION = 'mi_lab.agile_builder/2'

# Aggressive trims (issue 13, point 1), the envelope from mi_fdm.trim at 150 m: 65 deg banked turns
# (2.37 g; 60 deg is the example, 5 deg more keeps the flown turns clear of the 60 deg
# threshold of frac_aggressive), the steepest straight climb with 3 % margin (max 11.36 deg at 16
# m/s, where the climb angle is near its best: 12.5 deg at 14 m/s, 6.9 deg at 22 m/s), the steepest
# descent without airbrakes (the idle glide at 22 m/s is -10.1 deg) and a slow level trim. The
# aerodynamic minimum level speed is 5.0 m/s (alpha 3 deg below the stall: 1.3 V_s would be 6 m/s);
# 12 m/s is taken, because the tracker's gains were tuned near 22 m/s and a trim the tracker cannot
# hold would drop every maneuver through it.
AGILE_EXTRA_TRIMS = (
    TrimSpec('turn_l65_v22', 22.0, -65.0), TrimSpec('turn_r65_v22', 22.0, 65.0),
    TrimSpec('climb11_v16', 16.0, 0.0, 11.0), TrimSpec('descend10_v22', 22.0, 0.0, -10.0),
    TrimSpec('level_v12', 12.0),
)
AGILE_TRIMS = LIBRARY_TRIMS + AGILE_EXTRA_TRIMS


@dataclass(frozen=True)
class AgileSettings:
    """Settings of the agile build: optimiser, flight and re-fly (BuilderSettings), workers."""

    optimizer: OptimizerSettings = field(default_factory=OptimizerSettings)
    builder: BuilderSettings = field(default_factory=lambda: BuilderSettings(max_settle=1.5))


@dataclass(frozen=True)
class AgileDesign:
    """One maneuver to build: the optimisation problem and its trims' library ids."""

    problem: ManeuverProblem
    ids: tuple[int, int]


@dataclass(frozen=True)
class AgileReport:
    """Outcome of one design: kept or why not, IPOPT's status, times [s], errors [m]."""

    name: str
    kept: bool
    reason: str
    ipopt_status: str
    iterations: int
    solve_seconds: float
    optimal_time: float
    duration: float
    refly_mean_error: float
    refly_max_error: float


def transition_problems(trims: dict[str, FdmTrim], names: list[str]) -> list[ManeuverProblem]:
    """Minimum-time transition between every ordered pair of distinct trims, heading free.

    Ordered by the offset of the end trim in `names` (k -> k+1 for every k first, then k -> k+2,
    ...): every prefix of at least len(names) of them already links all trims in one cycle, so
    a build stopped early leaves no trim without a way in and out.
    """
    problems = []
    for offset in range(1, len(names)):
        for index, a in enumerate(names):
            b = names[(index + offset) % len(names)]
            ta, tb = trims[a], trims[b]
            guess = 1.0 + 0.12 * abs(ta.airspeed - tb.airspeed) + 0.6 * abs(ta.phi - tb.phi) \
                + 4.0 * abs(ta.gamma - tb.gamma)
            problems.append(ManeuverProblem(f'{a}_to_{b}', ta, tb, duration_guess=guess))
    return problems


def _turn_frames(sign: float, heading: float, bank: float, speed: float,
                 steps: int) -> tuple[Keyframe, ...]:
    """Keyframes of a level turn: roll in over the first 15 %, out over the last 15 %."""
    frames = [Keyframe(0.0, airspeed=speed)]
    for k in range(steps + 1):
        s = 0.15 + 0.7 * k / steps
        frames.append(Keyframe(s, sign * bank, 0.0, sign * heading * k / steps, speed, 0.05))
    frames.append(Keyframe(1.0, 0.0, 0.0, sign * heading, speed))
    return tuple(frames)


def aggressive_problems(trims: dict[str, FdmTrim]) -> list[ManeuverProblem]:
    """Maneuvers beyond trim pairs, from and to level flight, both sides, in minimum time."""
    level = trims['level_v22']
    problems = []
    bank = math.radians(75.0)  # ~4 g turns bank ~75 deg
    for side, sign in (('l', -1.0), ('r', 1.0)):
        # reversals at the load limit from each level speed, back to level 22 m/s
        for degrees in (90, 180, 270, 360):
            heading = sign * math.radians(degrees)
            for start in ('level_v19', 'level_v22', 'level_v25', 'level_v28'):
                if degrees in (270, 360) and start != 'level_v22':
                    continue
                t0 = trims[start]
                problems.append(ManeuverProblem(
                    f'turn{degrees}_{side}_from_{start}', t0, level, heading=heading,
                    guess=_turn_frames(sign, abs(heading), bank, t0.airspeed,
                                       max(1, degrees // 60)),
                    duration_guess=0.8 + abs(heading) / 1.6))
        # tight 360 back into the same trim, at 19 and 25 m/s too
        for speed in ('level_v19', 'level_v25'):
            t0 = trims[speed]
            problems.append(ManeuverProblem(
                f'turn360_{side}_{speed}', t0, t0, heading=sign * 2 * math.pi,
                guess=_turn_frames(sign, 2 * math.pi, bank, t0.airspeed, 6),
                duration_guess=4.5))
        # reversal into the opposite 45 deg turn, and 180 into a 65 deg turn
        problems.append(ManeuverProblem(
            f'turn180_{side}_into_turn65', level, trims[f'turn_{side}65_v22'],
            heading=sign * math.pi, guess=_turn_frames(sign, math.pi, bank, 22.0, 3),
            duration_guess=2.5))
        # wingover: climbing 90 deg turn over the top, descending out, opposite heading
        problems.append(ManeuverProblem(
            f'wingover_{side}', level, level, heading=sign * math.pi, end_up_min=-3.0,
            end_up_max=3.0, waypoints=((0.5, 'up_min', 12.0),),
            guess=(Keyframe(0.0), Keyframe(0.25, sign * 0.6, 0.5, sign * 0.6, 19.0),
                   Keyframe(0.5, sign * 1.4, 0.0, sign * 1.57, 15.0),
                   Keyframe(0.75, sign * 0.6, -0.5, sign * 2.5, 19.0),
                   Keyframe(1.0, 0.0, 0.0, sign * math.pi, 22.0)),
            duration_guess=5.0))
        # split-S: half roll to inverted, pull through the half loop, out level the other way
        inverted = quat_of(sign * math.pi * 0.999, 0.0, 0.0)
        problems.append(ManeuverProblem(
            f'split_s_{side}', level, level, heading=sign * math.pi, end_up_max=-5.0,
            waypoints=((0.3, 'inverted', 0.7),), turned_tolerance=math.radians(200),
            guess=(Keyframe(0.0), Keyframe(0.3, quaternion=tuple(inverted)),
                   Keyframe(0.6, quaternion=tuple(_body_pitch(inverted, math.pi / 2))),
                   Keyframe(1.0, quaternion=tuple(_body_pitch(inverted, math.pi)))),
            duration_guess=3.0))
        # climbing and descending turns
        for label, degrees, up_min, up_max in (('climbturn180', 180, 8.0, None),
                                               ('climbturn360', 360, 12.0, None),
                                               ('descturn360', 360, None, -20.0),
                                               ('descturn180', 180, None, -12.0)):
            heading = sign * math.radians(degrees)
            problems.append(ManeuverProblem(
                f'{label}_{side}', level, level, heading=heading, end_up_min=up_min,
                end_up_max=up_max,
                guess=_turn_frames(sign, abs(heading), math.radians(60), 22.0, degrees // 60),
                duration_guess=1.0 + abs(heading) / 1.0))
        # jink: sidestep 15 / 30 m, heading back to 0; S-turn: out 40 m and back on the line
        for offset in (15.0, 30.0):
            problems.append(ManeuverProblem(
                f'jink{offset:g}_{side}', level, level, heading=0.0, end_east=sign * offset,
                turned_tolerance=math.radians(10),
                guess=(Keyframe(0.0), Keyframe(0.25, sign * 1.2, 0.0, sign * 0.5),
                       Keyframe(0.5, 0.0, 0.0, sign * 0.7),
                       Keyframe(0.75, -sign * 1.2, 0.0, sign * 0.3), Keyframe(1.0)),
                duration_guess=2.0 + offset / 30.0))
        problems.append(ManeuverProblem(
            f'sturn_{side}', level, level, heading=0.0, end_east=0.0,
            waypoints=((0.5, 'east_min' if sign > 0 else 'east_max', sign * 40.0),),
            turned_tolerance=math.radians(10),
            guess=(Keyframe(0.0), Keyframe(0.15, sign * 1.2, 0.0, sign * 0.3),
                   Keyframe(0.35, sign * 0.3, 0.0, sign * 1.0),
                   Keyframe(0.5, -sign * 1.2, 0.0, sign * 0.8),
                   Keyframe(0.65, -sign * 1.2, 0.0, -sign * 0.8),
                   Keyframe(0.85, sign * 0.3, 0.0, -sign * 0.8), Keyframe(1.0)),
            duration_guess=5.0))
    return problems


def quat_of(phi: float, theta: float, psi: float) -> np.ndarray:
    from mi_common.frames import euler_to_quat
    return euler_to_quat(phi, theta, psi)


def _body_pitch(q: np.ndarray, angle: float) -> np.ndarray:
    from mi_common.frames import quat_multiply
    return quat_multiply(q, np.array([math.cos(angle / 2), 0.0, math.sin(angle / 2), 0.0]))


def agile_designs(trims: dict[str, FdmTrim]) -> list[AgileDesign]:
    """Every design of the agile library, with the library ids of its trims."""
    names = [s.name for s in AGILE_TRIMS]
    ids = {name: i for i, name in enumerate(names)}
    by_state = {id(trims[n]): n for n in names}
    # the cycle of transitions k -> k+1 first (it links every trim), then the aggressive
    # maneuvers and the other transitions taken in turn, so a build stopped early holds some
    # of both
    transitions = transition_problems(trims, names)
    cycle, rest = transitions[:len(names)], transitions[len(names):]
    aggressive = aggressive_problems(trims)
    mixed = [p for pair in zip(aggressive, rest, strict=False) for p in pair]
    problems = cycle + mixed + aggressive[len(mixed) // 2:] + rest[len(mixed) // 2:]
    return [AgileDesign(p, (ids[by_state[id(p.start)]], ids[by_state[id(p.end)]]))
            for p in problems]


def optimized_reference(solution: OptimizedTrajectory, end: FdmTrim, period: float,
                        tail: float) -> Reference:
    """The optimum as a tracker reference at `period` [s], then `end` held for `tail` [s]."""
    t, states, controls = solution.sample(period)
    x9 = np.empty((len(t), 9))
    for k, x in enumerate(states):
        _, alpha, beta = air_data(x)
        phi, theta, psi = quat_to_euler(x[6:10])
        x9[k] = alpha, beta, phi, theta, psi, x[3], x[10], x[11], x[12]
    x9[:, 4] = np.unwrap(x9[:, 4])
    hold = chain_reference([end], (), 0.0, period, tail)
    hold = rotate_reference(hold, x9[-1, 4], states[-1, 0:3])
    return Reference(time=np.concatenate([t, t[-1] + hold.time[1:]]),
                     position=np.vstack([states[:, 0:3], hold.position[1:]]),
                     state=np.vstack([x9, hold.state[1:]]),
                     controls=np.vstack([controls, hold.controls[1:]]))


def optimizers(settings: AgileSettings, params: DriftParams = DRIFT
               ) -> tuple[ManeuverOptimizer, ManeuverOptimizer]:
    """The minimum-time optimiser and the time-weighted one of the second try (10x the
    actuator-rate penalty); each keeps its NLPs, so build them once per process."""
    s = settings.optimizer
    return (ManeuverOptimizer(s, params),
            ManeuverOptimizer(replace(s, rate_weight=10 * s.rate_weight), params))


def load_violation(maneuver: Maneuver, limits: LoadLimits, altitude: float,
                   params: DriftParams = DRIFT, load_function=None) -> str:
    """Why the flown `maneuver` breaks the structural `limits` [g] at a stored sample (flown at
    `altitude` [m]), or '' when it does not."""
    n = load_factor(maneuver, altitude, params, load_function)
    if n.min() < limits.negative or n.max() > limits.positive:
        return (f'flown load factor {n.min():.2f}..{n.max():.2f} g outside '
                f'{limits.negative:g}..{limits.positive:g} g')
    return ''


def build_design(design: AgileDesign, settings: AgileSettings, params: DriftParams = DRIFT,
                 solvers: tuple[ManeuverOptimizer, ManeuverOptimizer] | None = None,
                 load_function=None) -> tuple[AgileReport, Maneuver | None]:
    """Optimise, fly, check the flown load factor and re-fly one design; never raises for a
    failed design (the report says).

    `solvers`: `optimizers(settings, params)`, `load_function`: `load_factor_function(params)`,
    reused across designs (built when None)."""
    problem = design.problem
    first, second = solvers or optimizers(settings, params)
    solution = first.solve(problem)
    if not solution.success:
        # second try, time-weighted, from a shorter first guess (the failures seen are speed
        # changes, whose optimum dives)
        retry = second.solve(replace(problem, duration_guess=0.6 * problem.duration_guess))
        if retry.success:
            solution = retry
    base = dict(name=problem.name, ipopt_status=solution.status,
                iterations=solution.iterations, solve_seconds=solution.solve_seconds,
                optimal_time=solution.duration)
    if not solution.success:
        return AgileReport(kept=False, reason=f'solve failed: {solution.status}',
                           duration=math.nan, refly_mean_error=math.nan,
                           refly_max_error=math.nan, **base), None
    b = settings.builder
    ctl = b.controller
    start = problem.start
    x0 = _start_state(start)
    try:
        reference = optimized_reference(solution, problem.end, ctl.sample_period, b.max_settle)
        flown = _fly_reference(reference, x0, start.controls, reference.duration, ctl)
        result = _to_maneuver(flown, problem.end, solution.duration, b, problem.name,
                              KIND_MANEUVER, design.ids)
        if isinstance(result, str):
            return AgileReport(kept=False, reason=result, duration=math.nan,
                               refly_mean_error=math.nan, refly_max_error=math.nan,
                               **base), None
        reason = load_violation(result, settings.optimizer.load, b.altitude, params,
                                load_function)
        if reason:
            return AgileReport(kept=False, reason=reason, duration=result.duration,
                               refly_mean_error=math.nan, refly_max_error=math.nan,
                               **base), None
        mean_error, max_error = refly_error(result, start, ctl)
    except FdmError as error:  # ground contact, divergence while tracking
        return AgileReport(kept=False, reason=f'flight failed: {error}', duration=math.nan,
                           refly_mean_error=math.nan, refly_max_error=math.nan, **base), None
    kept = max_error <= b.refly_max_error
    reason = 'ok' if kept else f're-fly error {max_error:.1f} m > {b.refly_max_error:g} m'
    return AgileReport(kept=kept, reason=reason, duration=result.duration,
                       refly_mean_error=mean_error, refly_max_error=max_error,
                       **base), (result if kept else None)


def cache_key(settings: AgileSettings, params: DriftParams) -> str:
    """16 hex digits naming the cache of one build configuration (settings, FDM, generator)."""
    text = json.dumps({'settings': repr(settings), 'fdm': params_hash(params),
                       'generator': GENERATOR_VERSION}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _cache_file(cache_dir: Path, design: AgileDesign) -> Path:
    problem = hashlib.sha256(repr(design).encode()).hexdigest()[:8]
    return cache_dir / f'{design.problem.name}-{problem}.npz'


def _save_result(path: Path, report: AgileReport, maneuver: Maneuver | None) -> None:
    arrays = {'report': np.frombuffer(json.dumps(asdict(report)).encode(), np.uint8)}
    if maneuver is not None:
        arrays.update(time=maneuver.time, position=maneuver.position, heading=maneuver.heading,
                      state=maneuver.state, controls=maneuver.controls)
    atomic_write(path, lambda f: np.savez(f, **arrays), overwrite=True)


def _load_result(path: Path, design: AgileDesign) -> tuple[AgileReport, Maneuver | None] | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            report = AgileReport(**json.loads(data['report'].tobytes().decode()))
            if not report.kept:
                return report, None
            maneuver = Maneuver(id=-1, name=report.name, kind=KIND_MANEUVER,
                                start_trim=design.ids[0], end_trim=design.ids[1],
                                time=data['time'], position=data['position'],
                                heading=data['heading'], state=data['state'],
                                controls=data['controls'])
            return report, maneuver
    except (OSError, ValueError, KeyError, TypeError):
        return None  # unreadable cache entry: build it again


# Per worker process: the optimisers with their NLPs (the process pool's initializer fills it).
_WORKER: dict = {}


def _init_worker(settings: AgileSettings, params: DriftParams) -> None:
    _WORKER['solvers'] = optimizers(settings, params)
    _WORKER['load'] = load_factor_function(params)


def _worker(design: AgileDesign, settings: AgileSettings, params: DriftParams,
            path: Path) -> tuple[AgileReport, Maneuver | None]:
    report, maneuver = build_design(design, settings, params, _WORKER.get('solvers'),
                                    _WORKER.get('load'))
    _save_result(path, report, maneuver)
    return report, maneuver


def build_agile_library(cache_root: Path, settings: AgileSettings = AgileSettings(),
                        workers: int = 2, params: DriftParams = DRIFT,
                        select: Callable[[AgileDesign], bool] | None = None,
                        progress: Callable[[int, int, str], None] | None = None
                        ) -> tuple[Library, list[AgileReport]]:
    """Build (or resume) the agile library; per-design results are cached under `cache_root`.

    `select` keeps a subset of the designs (tests, trials); `progress(done, total, name)`.
    `workers` 0 builds nothing new: the library is assembled from the cache and the designs
    not in it are reported as not built (for a build stopped early; rerun to finish it).
    """
    if params is not DRIFT:
        raise LibraryError('the builder flies the default Drift model only')
    b = settings.builder
    trims = solve_trims(AGILE_TRIMS, params, b.altitude)
    library_trims = tuple(_library_trim(i, s, trims[s.name]) for i, s in enumerate(AGILE_TRIMS))
    designs = agile_designs(trims)
    if select is not None:
        designs = [d for d in designs if select(d)]
    cache_dir = Path(cache_root) / cache_key(settings, params)
    cache_dir.mkdir(parents=True, exist_ok=True)
    results: dict[str, tuple[AgileReport, Maneuver | None]] = {}
    todo = []
    for design in designs:
        cached = _load_result(_cache_file(cache_dir, design), design)
        if cached is None:
            todo.append(design)
        else:
            results[design.problem.name] = cached
    total = len(designs)
    if progress:
        progress(len(results), total, f'{len(results)} cached')
    if todo and workers == 0:
        for design in todo:
            results[design.problem.name] = AgileReport(
                name=design.problem.name, kept=False, reason='not built (build stopped early)',
                ipopt_status='', iterations=0, solve_seconds=math.nan, optimal_time=math.nan,
                duration=math.nan, refly_mean_error=math.nan, refly_max_error=math.nan), None
    elif todo:
        os.environ.setdefault('OMP_NUM_THREADS', '1')
        with ProcessPoolExecutor(max_workers=max(1, workers), initializer=_init_worker,
                                 initargs=(settings, params)) as pool:
            futures = {pool.submit(_worker, d, settings, params,
                                   _cache_file(cache_dir, d)): d for d in todo}
            for future in as_completed(futures):
                design = futures[future]
                results[design.problem.name] = future.result()
                if progress:
                    progress(len(results), total, design.problem.name)
    reports, maneuvers = [], []
    for design in designs:  # library order is the design order, whatever finished first
        report, maneuver = results[design.problem.name]
        reports.append(report)
        if maneuver is not None:
            maneuvers.append(replace(maneuver, id=len(maneuvers)))
    library = Library(trims=library_trims, maneuvers=tuple(maneuvers),
                      sample_period=b.sample_period, fdm_hash=params_hash(params),
                      generator_version=GENERATOR_VERSION,
                      info={'altitude': b.altitude, 'designs': len(designs), 'kind': 'agile',
                            'load_limits_g': [settings.optimizer.load.negative,
                                              settings.optimizer.load.positive],
                            'load_margin_g': settings.optimizer.load_margin})
    return library, reports
