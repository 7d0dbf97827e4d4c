"""Build the Maneuver Automaton library by flying the Drift flight model (paper Sec. IV.B, IV.E).

Trims come from the trim solver. Every maneuver is flown on the nonlinear FDM, closed loop: the
primitive tracker (mi_controller) follows a *design reference* (a smooth blend through a chain of
trims), and what the FDM actually flew is recorded, so each stored maneuver is dynamically
feasible by construction. The basic fighter maneuvers (loop, Immelmann, barrel roll) are flown
from scripted pilot-style stick inputs (the pilot watches the attitude to end each phase) and then
recovered closed loop into level trim. A maneuver ends once its state has stayed within
`EndTolerance` of its end trim for `settle_time`; it is re-flown from its start trim with the
tracker and dropped when the tracking error exceeds `refly_max_error` (reported, not hidden).

Frames: NED, each maneuver starts at the origin with heading 0; headings are unwrapped.
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from mi_common.frames import euler_to_quat, wrap_angle
from mi_controller.controller import DEFAULT_SETTINGS, ControllerSettings, euler_rate_matrix
from mi_controller.reference import Reference
from mi_controller.scenarios import fly_closed_loop
from mi_fdm.params import DRIFT, DriftParams, params_hash
from mi_fdm.simulator import Simulator, body_to_ned
from mi_fdm.trim import Trim as FdmTrim
from mi_fdm.trim import trim
from mi_planner.errors import LibraryError
from mi_planner.library import KIND_FIGHTER, KIND_MANEUVER, Library, Maneuver, Trim

GENERATOR_VERSION = 'mi_lab.library_builder/1'
GRAVITY = 9.80665  # [m/s^2]


@dataclass(frozen=True)
class TrimSpec:
    """A trim to solve for: airspeed [m/s], bank [deg] (positive right), climb angle [deg]."""

    name: str
    airspeed: float
    bank_deg: float = 0.0
    gamma_deg: float = 0.0

    @property
    def turn_rate(self) -> float:
        """Coordinated-turn heading rate [rad/s] for the bank, g tan(phi) / V."""
        return GRAVITY * math.tan(math.radians(self.bank_deg)) / self.airspeed


# The library's trims: level flight across the speed range, coordinated turns at two bank
# angles each way, a climb (near the 22 m/s thrust limit) and a descent.
LIBRARY_TRIMS = (
    TrimSpec('level_v16', 16.0), TrimSpec('level_v19', 19.0), TrimSpec('level_v22', 22.0),
    TrimSpec('level_v25', 25.0), TrimSpec('level_v28', 28.0),
    TrimSpec('turn_l30_v22', 22.0, -30.0), TrimSpec('turn_r30_v22', 22.0, 30.0),
    TrimSpec('turn_l45_v22', 22.0, -45.0), TrimSpec('turn_r45_v22', 22.0, 45.0),
    TrimSpec('climb4_v22', 22.0, 0.0, 4.0), TrimSpec('descend6_v22', 22.0, 0.0, -6.0),
)

# Steeper conditions the aggressive maneuvers pass through (not library trims).
TRANSIT_TRIMS = (
    TrimSpec('turn_l60_v22', 22.0, -60.0), TrimSpec('turn_r60_v22', 22.0, 60.0),
    TrimSpec('climbturn_l30', 22.0, -30.0, 2.0), TrimSpec('climbturn_r30', 22.0, 30.0, 2.0),
    TrimSpec('spiral_l45', 22.0, -45.0, -10.0), TrimSpec('spiral_r45', 22.0, 45.0, -10.0),
)


@dataclass(frozen=True)
class EndTolerance:
    """How close (eq. 1 state) a maneuver's end must be to its end trim (rad, m/s, rad/s)."""

    alpha: float = math.radians(2.0)
    beta: float = math.radians(2.0)
    phi: float = math.radians(3.0)
    theta: float = math.radians(3.0)
    u: float = 0.5
    rate: float = math.radians(4.0)

    def within(self, x9: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Rows of x9 (N, 9) within tolerance of target (9,), psi ignored (symmetry)."""
        d = np.abs(x9 - target)
        d[:, :5] = np.abs(wrap_angle(x9[:, :5] - target[:5]))
        return ((d[:, 0] <= self.alpha) & (d[:, 1] <= self.beta) & (d[:, 2] <= self.phi)
                & (d[:, 3] <= self.theta) & (d[:, 5] <= self.u)
                & np.all(d[:, 6:9] <= self.rate, axis=1))


@dataclass(frozen=True)
class BuilderSettings:
    """Settings of the library build (times [s], distances [m])."""

    sample_period: float = 0.1          # library sample spacing
    ramps: tuple[float, ...] = (1.0, 2.5, 4.0)  # transition ramp durations, one maneuver each
    lead_time: float = 0.5              # start trim held before the first ramp
    settle_time: float = 0.5            # end state must stay within tolerance this long
    max_settle: float = 20.0            # give up when not settled this long after the design end
    refly_max_error: float = 8.0        # re-fly check: max position error accepted
    altitude: float = 150.0             # flown at this altitude (results are altitude-relative)
    tolerance: EndTolerance = field(default_factory=EndTolerance)
    controller: ControllerSettings = DEFAULT_SETTINGS


@dataclass(frozen=True)
class ManeuverReport:
    """Build outcome of one maneuver: kept or why not, and its re-fly tracking error [m]."""

    name: str
    kept: bool
    reason: str
    duration: float
    refly_mean_error: float
    refly_max_error: float


def solve_trims(specs: Sequence[TrimSpec], params: DriftParams = DRIFT,
                altitude: float = 150.0) -> dict[str, FdmTrim]:
    """Trim solutions by name; raises the trim solver's TrimError naming the failing spec."""
    return {s.name: trim(s.airspeed, math.radians(s.gamma_deg), s.turn_rate, params=params,
                         altitude=altitude) for s in specs}


def chain_reference(chain: Sequence[FdmTrim], holds: Sequence[float], ramp: float,
                    period: float, tail: float) -> Reference:
    """Design reference through trims chain[0] -> chain[1] -> ...: trim k is held holds[k] [s],
    then blended into trim k+1 by a smoothstep over `ramp` [s]; the last trim is held `tail` [s].

    Kinematically consistent: Euler rates are the derivatives of the blended angles, body rates
    follow through eq. 2's matrix, positions integrate the inertial velocity. Starts at the NED
    origin with heading 0. `period` [s] is the sample spacing.
    """
    if len(holds) != len(chain) - 1:
        raise LibraryError('a trim chain needs one hold time per transition')
    switches = np.cumsum(holds) + ramp * np.arange(len(holds))
    duration = float(switches[-1] + ramp + tail) if len(holds) else tail
    t = np.arange(0.0, duration + period / 2, period)
    # weight of each trim: piecewise smoothstep from trim k to k+1
    index = np.zeros_like(t, dtype=int)
    w = np.zeros_like(t)
    for k, start in enumerate(switches):
        s = np.clip((t - start) / ramp, 0.0, 1.0)
        active = t >= start
        index[active] = k
        w[active] = (s * s * (3 - 2 * s))[active]

    def blend(attribute: str) -> np.ndarray:
        values = np.array([getattr(tr, attribute) for tr in chain] + [getattr(chain[-1],
                                                                              attribute)])
        return (1 - w) * values[index] + w * values[index + 1]

    speed, alpha = blend('airspeed'), blend('alpha')
    phi, theta, turn_rate = blend('phi'), blend('theta'), blend('turn_rate')
    controls_all = np.array([tr.controls for tr in chain] + [chain[-1].controls])
    controls = ((1 - w)[:, None] * controls_all[index] + w[:, None] * controls_all[index + 1])
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (turn_rate[1:] + turn_rate[:-1]) * period)])
    phi_dot, theta_dot = np.gradient(phi, t), np.gradient(theta, t)
    body = np.column_stack([speed * np.cos(alpha), np.zeros_like(t), speed * np.sin(alpha)])
    x = np.zeros(13)
    velocity = np.empty_like(body)
    rates = np.empty_like(body)
    for k in range(len(t)):
        x[6:10] = euler_to_quat(phi[k], theta[k], psi[k])
        velocity[k] = body_to_ned(x) @ body[k]
        rates[k] = (euler_rate_matrix(phi[k], theta[k])[:3, :3]
                    @ [phi_dot[k], theta_dot[k], turn_rate[k]])
    steps = 0.5 * (velocity[1:] + velocity[:-1]) * period
    path = np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
    state = np.column_stack([alpha, np.zeros_like(t), phi, theta, psi, body[:, 0], rates])
    return Reference(time=t, position=path, state=state, controls=controls)


@dataclass(frozen=True)
class _Flown:
    """A closed-loop or scripted flight at the FDM rate: time, position (N,3), x9 (N,9),
    commanded controls (N,4), final FDM state and actual controls."""

    time: np.ndarray
    position: np.ndarray
    x9: np.ndarray
    controls: np.ndarray
    final_state: np.ndarray
    final_controls: np.ndarray


def _start_state(start: FdmTrim) -> np.ndarray:
    x = start.state.copy()
    x[0:3] = 0.0, 0.0, x[2]
    return x


def _fly_reference(reference: Reference, state: np.ndarray, controls: np.ndarray,
                   duration: float, settings: ControllerSettings) -> _Flown:
    run = fly_closed_loop(reference, state, controls, duration, settings)
    return _Flown(time=run.time, position=run.position, x9=run.eq1, controls=run.controls,
                  final_state=run.states[-1], final_controls=run.controls[-1])


def _concatenate(first: _Flown, second: _Flown) -> _Flown:
    """`second` continues `first` (its sample 0 is `first`'s final state and is dropped)."""
    return _Flown(time=np.concatenate([first.time, first.time[-1] + second.time[1:]]),
                  position=np.vstack([first.position, second.position[1:]]),
                  x9=np.vstack([first.x9, second.x9[1:]]),
                  controls=np.vstack([first.controls, second.controls[1:]]),
                  final_state=second.final_state, final_controls=second.final_controls)


def _to_maneuver(flown: _Flown, end: FdmTrim, design_end: float, settings: BuilderSettings,
                 name: str, kind: str, ids: tuple[int, int]) -> Maneuver | str:
    """Cut the flight where it has settled into `end`; decimate; Maneuver or a failure reason."""
    target = np.array([end.alpha, end.beta, end.phi, end.theta, 0.0, end.state[3],
                       *end.state[10:13]])
    ok = settings.tolerance.within(flown.x9, target)
    dt = flown.time[1] - flown.time[0]
    need = max(1, int(round(settings.settle_time / dt)))
    run = np.convolve(ok.astype(int), np.ones(need, int), mode='valid') == need
    candidates = np.nonzero(run & (flown.time[:len(run)] >= design_end))[0]
    if not len(candidates):
        return 'never settled into its end trim'
    stride = int(round(settings.sample_period / dt))
    last = int(math.ceil(candidates[0] / stride)) * stride
    if last >= len(flown.time):
        return 'never settled into its end trim'
    keep = slice(0, last + 1, stride)
    heading = np.unwrap(flown.x9[keep, 4])
    state = flown.x9[keep].copy()
    state[:, 4] = heading
    position = flown.position[keep] - flown.position[0]
    return Maneuver(id=-1, name=name, kind=kind, start_trim=ids[0], end_trim=ids[1],
                    time=flown.time[keep] - flown.time[0], position=position, heading=heading,
                    state=state, controls=flown.controls[keep])


def refly_error(maneuver: Maneuver, start: FdmTrim,
                settings: ControllerSettings = DEFAULT_SETTINGS) -> tuple[float, float]:
    """Fly `maneuver` again from its start trim with the tracker: (mean, max) position error
    [m]."""
    x0 = _start_state(start)
    reference = Reference(time=maneuver.time, position=maneuver.position + x0[0:3],
                          state=maneuver.state, controls=maneuver.controls)
    run = fly_closed_loop(reference, x0, start.controls, maneuver.duration, settings)
    return float(np.mean(run.position_error)), float(np.max(run.position_error))


@dataclass(frozen=True)
class ManeuverDesign:
    """A maneuver to fly: the trim chain of its design reference (names), or a stick script."""

    name: str
    chain: tuple[str, ...]
    holds: tuple[float, ...]
    ramp: float
    kind: str = KIND_MANEUVER
    script: Callable | None = None  # BFMs: fly(sim, step), see _bfm_script


def transition_designs(settings: BuilderSettings) -> list[ManeuverDesign]:
    """One maneuver per ordered pair of distinct library trims and ramp duration."""
    names = [s.name for s in LIBRARY_TRIMS]
    return [ManeuverDesign(f'{a}_to_{b}_r{ramp:g}', (a, b), (settings.lead_time,), ramp)
            for ramp in settings.ramps for a in names for b in names if a != b]


def aggressive_designs(settings: BuilderSettings) -> list[ManeuverDesign]:
    """Reversals, 90 deg breaks, S-turns, climbing turns, spirals and wingovers from level."""
    lead = settings.lead_time
    designs = []
    for side, other in (('l', 'r'), ('r', 'l')):
        turn60 = f'turn_{side}60_v22'
        # 60 deg bank at 22 m/s turns g tan(60 deg) / V = 44 deg/s; heading change ~ 44 deg/s *
        # (hold + ramp), the two half ramps counting as one ramp at full rate
        for label, hold in (('break90', 1.05), ('reversal180', 3.1), ('reversal270', 5.1)):
            designs.append(ManeuverDesign(f'{label}_{side}', ('level_v22', turn60, 'level_v22'),
                                          (lead, hold), 1.0))
        designs.append(ManeuverDesign(
            f'sturn_{side}', ('level_v22', turn60, f'turn_{other}60_v22', 'level_v22'),
            (lead, 2.5, 2.5), 1.0))
        designs.append(ManeuverDesign(
            f'climbturn_{side}', ('level_v22', f'climbturn_{side}30', 'level_v22'),
            (lead, 6.0), 1.5))
        designs.append(ManeuverDesign(
            f'spiral_{side}', ('level_v22', f'spiral_{side}45', 'level_v22'), (lead, 6.0), 1.5))
        designs.append(ManeuverDesign(
            f'wingover_{side}', ('level_v22', 'climb4_v22', f'spiral_{side}45', 'level_v22'),
            (lead, 2.0, 4.0), 1.5))
        for start in ('level_v19', 'level_v25'):
            designs.append(ManeuverDesign(
                f'reversal180_{side}_from_{start}', (start, turn60, 'level_v22'), (lead, 3.1),
                1.5))
    return designs


def _bfm_script(phases: Sequence[tuple[np.ndarray, Callable[[float, float], bool]]]):
    """A stick script: each phase holds a command (4,) until its test(pitch_turned, roll_turned)
    [rad, integrated body rates q and p] says stop. Returns fly(sim, step), which drives `step`
    (a recording Simulator.step) and reads the attitude from `sim`."""

    def fly(sim: Simulator, step: Callable[[np.ndarray], None], limit: float = 30.0) -> None:
        pitched = rolled = 0.0
        for command, done in phases:
            while not done(pitched, rolled):
                if sim.time > limit:
                    raise LibraryError('stick script did not finish')
                step(command)
                pitched += sim.state[11] * sim.dt
                rolled += sim.state[10] * sim.dt

    return fly


def fighter_designs(trims: dict[str, FdmTrim]) -> list[ManeuverDesign]:
    """The three basic fighter maneuvers of Sec. IV.E, as pilot-style stick scripts from level
    22 m/s flight: full throttle and a firm pull for the loop; a half loop then a half roll for
    the Immelmann; a rolling pull for the barrel roll. Elevator negative = nose up."""
    c = trims['level_v22'].controls
    de, da, dr, _ = c
    pull = np.array([de - 0.22, da, dr, 1.0])
    roll = np.array([de - 0.05, da + 0.35, dr, 1.0])
    barrel = np.array([de - 0.12, da + 0.12, dr, 1.0])
    return [
        ManeuverDesign('loop', ('level_v22', 'level_v22'), (), 0.0, KIND_FIGHTER, _bfm_script(
            [(pull, lambda q, p: q >= 2 * math.pi - 0.35)])),
        ManeuverDesign('immelmann', ('level_v22', 'level_v22'), (), 0.0, KIND_FIGHTER,
                       _bfm_script([(pull, lambda q, p: q >= math.pi - 0.15),
                                    (roll, lambda q, p: p >= math.pi - 0.2)])),
        ManeuverDesign('barrel_roll', ('level_v22', 'level_v22'), (), 0.0, KIND_FIGHTER,
                       _bfm_script([(barrel, lambda q, p: p >= 2 * math.pi - 0.3)])),
    ]


def fly_design(design: ManeuverDesign, trims: dict[str, FdmTrim], settings: BuilderSettings,
               ids: tuple[int, int]) -> Maneuver | str:
    """Fly one design on the FDM; the Maneuver, or the reason it failed."""
    start, end = trims[design.chain[0]], trims[design.chain[-1]]
    x0 = _start_state(start)
    ctl = settings.controller
    if design.script is None:
        reference = chain_reference([trims[n] for n in design.chain], design.holds, design.ramp,
                                    ctl.sample_period, settings.max_settle)
        reference = replace_start(reference, x0)
        design_end = reference.duration - settings.max_settle
        flown = _fly_reference(reference, x0, start.controls, reference.duration, ctl)
    else:
        sim = Simulator(dt=ctl.sample_period)
        sim.reset(x0, start.controls)
        history = [(0.0, x0[0:3].copy(), sim.observe().eq1_state)]
        commands = []

        def record_step(command: np.ndarray) -> None:
            sim.step(command)
            commands.append(np.array(command))
            history.append((sim.time, sim.state[0:3].copy(), sim.observe().eq1_state))

        design.script(sim, record_step)
        scripted = _Flown(time=np.array([h[0] for h in history]),
                          position=np.array([h[1] for h in history]),
                          x9=np.array([h[2] for h in history]),
                          controls=np.vstack([commands, commands[-1:]]),
                          final_state=sim.state, final_controls=sim.controls)
        # recovery: level trim at the current heading, pure state feedback (no path to rejoin)
        obs = sim.observe()
        hold = chain_reference([end], (), 0.0, ctl.sample_period, settings.max_settle)
        hold = rotate_reference(hold, obs.psi, obs.position_ned)
        recovery = _fly_reference(hold, sim.state, sim.controls, hold.duration,
                                  replace(ctl, position_feedback=False))
        flown = _concatenate(scripted, recovery)
        design_end = scripted.time[-1]
    return _to_maneuver(flown, end, design_end, settings, design.name, design.kind, ids)


def replace_start(reference: Reference, x0: np.ndarray) -> Reference:
    """The reference translated to start at x0's position (NED [m])."""
    return Reference(time=reference.time, position=reference.position + x0[0:3],
                     state=reference.state, controls=reference.controls)


def rotate_reference(reference: Reference, heading: float, origin: np.ndarray) -> Reference:
    """The reference rotated by `heading` [rad] about the vertical and moved to `origin`."""
    c, s = math.cos(heading), math.sin(heading)
    p = reference.position
    position = np.column_stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1], p[:, 2]])
    state = reference.state.copy()
    state[:, 4] += heading
    return Reference(time=reference.time, position=position + origin, state=state,
                     controls=reference.controls)


def build_library(settings: BuilderSettings = BuilderSettings(), params: DriftParams = DRIFT,
                  progress: Callable[[int, int, str], None] | None = None
                  ) -> tuple[Library, list[ManeuverReport]]:
    """Solve the trims, fly every design, re-fly every maneuver; the library and a report."""
    if params is not DRIFT:
        raise LibraryError('the builder flies the default Drift model only')
    trims = solve_trims(LIBRARY_TRIMS + TRANSIT_TRIMS, params, settings.altitude)
    trim_ids = {s.name: i for i, s in enumerate(LIBRARY_TRIMS)}
    library_trims = tuple(_library_trim(i, s, trims[s.name]) for i, s in enumerate(LIBRARY_TRIMS))
    designs = (transition_designs(settings) + aggressive_designs(settings)
               + fighter_designs(trims))
    maneuvers: list[Maneuver] = []
    reports: list[ManeuverReport] = []
    for n, design in enumerate(designs):
        if progress:
            progress(n, len(designs), design.name)
        ids = (trim_ids[design.chain[0]], trim_ids[design.chain[-1]])
        result = fly_design(design, trims, settings, ids)
        if isinstance(result, str):
            reports.append(ManeuverReport(design.name, False, result, math.nan, math.nan,
                                          math.nan))
            continue
        mean_error, max_error = refly_error(result, trims[design.chain[0]], settings.controller)
        kept = max_error <= settings.refly_max_error
        reason = 'ok' if kept else (f're-fly error {max_error:.1f} m > '
                                    f'{settings.refly_max_error:g} m')
        reports.append(ManeuverReport(design.name, kept, reason, result.duration, mean_error,
                                      max_error))
        if kept:
            maneuvers.append(replace(result, id=len(maneuvers)))
    if progress:
        progress(len(designs), len(designs), 'done')
    library = Library(trims=library_trims, maneuvers=tuple(maneuvers),
                      sample_period=settings.sample_period, fdm_hash=params_hash(params),
                      generator_version=GENERATOR_VERSION,
                      info={'altitude': settings.altitude, 'designs': len(designs)})
    return library, reports


def _library_trim(index: int, spec: TrimSpec, solved: FdmTrim) -> Trim:
    x = solved.state
    x9 = np.array([solved.alpha, solved.beta, solved.phi, solved.theta, 0.0, x[3],
                   x[10], x[11], x[12]])
    return Trim(id=index, name=spec.name, airspeed=solved.airspeed,
                flight_path_angle=solved.gamma, turn_rate=solved.turn_rate, state=x,
                controls=solved.controls, x9=x9,
                velocity=np.array([solved.dx, solved.dy, solved.dz, solved.dpsi]))
