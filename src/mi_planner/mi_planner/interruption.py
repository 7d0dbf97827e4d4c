"""Re-planning with Maneuver Interruption: Algorithm 1 of the paper (Sec. III.C) around Hybrid A*.

Each step (`Replanner.step`) gets the known obstacles (already updated by the sensor: lines 2-3 of
Algorithm 1) and decides, in this order:

1. Is the remaining trajectory of the current plan cut, i.e. within the bumper of a known
   obstacle (line 5: S.trajectory and O intersect)?
2. If cut and the aircraft is in a TRIM segment: re-plan from the current trim state (the plain
   Maneuver Automaton can always do that) -> REPLANNED_FROM_TRIM.
3. If cut, the aircraft is in a maneuver, interruption is on and the time since the last switch
   exceeds t_h (line 5): Algorithm 1, lines 6-13. The queue holds the connections out of the
   current maneuver at samples from the current one onwards whose prefix (the current maneuver
   from now to the switch sample) is itself collision-free; each popped connection C starts a
   Hybrid A* from C's target sample, placed by the splice at the source sample's world pose
   (the rest of the target maneuver is the search's forced first edge). The first success
   replaces the plan -> INTERRUPTED. Of the connections from one switch sample into one target
   maneuver only the smallest t_ab enters the queue.
4. Otherwise, if cut and in a maneuver (interruption off, within t_h, or no connection worked):
   the Maneuver Automaton's only option, re-planning from the end of the current maneuver, if
   the rest of it is clear and it ends in its end trim (a maneuver cut short by an earlier
   interruption ends at the switch instead) -> REPLANNED_FROM_TRIM; else the plan is kept ->
   FAILED. With
   interruption off this is the baseline Maneuver Automaton.
5. Not cut, but the plan ends less than `replan_distance` ahead of the aircraft (in x) short of
   the goal: extend it by re-planning from the current trim, or from the end of the current
   maneuver -> REPLANNED_FROM_TRIM (FAILED keeps the still valid plan).

Priority order of the queue (`priority`): 'earliest' (default) pops the earliest switch sample
first, ties by the smallest t_ab: the sooner the aircraft leaves a maneuver that is heading into
an obstacle, the more room the new plan has, and every later switch sample only shortens the
remaining distance; t_ab then picks the smoothest of the switches at that sample. 't_ab' pops the
smallest eq. 1 distance first (smallest state discontinuity, ties by the earlier sample).

Trigger (`trigger`): 'extended' (default) is the above: any cut of the remaining plan fires,
and the queue holds switch samples from now to the last clear sample of the current maneuver.
'literal' is the paper's reading of Algorithm 1 (Sec. III.C: "when the current maneuver is
projected to hit an obstacle", `currPlan[i].getConnections()`): only a cut within the rest of
the CURRENT maneuver fires an interruption, and the queue holds the connections at the current
sample only (a switch now, no switch scheduled at a later sample); the next decision tries the
then current sample, so in a maneuver a failed literal interruption is retried at every step
(no `retry_interval` wait). A cut further on, or one met in a trim, takes steps 2, 4 and 5 as in
'extended'.

Start of a re-plan (`replan_from`): 'reference' (default) starts every re-plan from the
reference, as above (the paper's planner). 'flown' starts it from the flown state given to
`step` (`FlownState`: the aircraft's pose and eq. 1 state): the re-plan's current primitive and
sample become the library sample nearest the flown eq. 1 state, x = [alpha beta phi theta psi u p
q r] with distance ||w * (x_flown - x_sample)|| (eq. 1, the connection library's weights; psi
left out, the placement aligns it), placed so that the sample's pose is the aircraft's pose.
Candidates (`anchor`): 'library' (default) the samples of the current segment, then every
trim, then every maneuver sample (ties go to that order), with interruption on; with it off
only the current segment's (the Maneuver Automaton cannot leave its primitive). So with
interruption a gust may move the anchor into another primitive, without a connection and
without an interruption being counted. 'segment': the current segment's samples only, with
interruption on too, so a re-plan leaves the flown primitive only through a connection (a
counted interruption) or at its end. On the development seeds 'segment' tracks closer in
moderate air and crosses fewer fields (docs/results/robustness/development/README.md: where a
flown re-plan anchors). Steps 2-5 then run from that anchor (the clear samples are those of
the anchored maneuver). Without a flown state (kinematic tracking, or a
caller that has none) the reference is used.
Two options of a flown re-plan, both off in ReplannerSettings (the reported profiles set
`deviation_replan` 10 m: mi_planner.profile; docs/results/robustness/development/agile.md: the
ground contacts): `deviation_replan` > 0 [m] also fires step 5's re-plan when the
flown position is farther than that from the reference (otherwise a plan clear of obstacles is
kept however far the aircraft has left it); `widen_band_to_flown` lets a re-plan that starts
outside the altitude band plan in the band widened to the flown altitude (it may not leave the
band farther), where it would otherwise fail at its start.

Wind (`Replanner.wind`, NED [m/s]; mi_planner.plan's module docstring): every plan, search,
splice and anchor places the primitives in the air mass drifting at that steady wind, so the
cut check, the connections' splices and the reference (the plan's trajectory) all use the
displaced path; a splice keeps the switch sample's ground position (the target's frame is
shifted by wind (t_switch - t_target), both times since their maneuver's sample 0).

Plans are searched to x_goal = min(goal line, aircraft x + horizon); unknown space is free. Times
are sim times [s]; a new plan starts (plan time 0) at the decision time. A failed re-plan is
retried when the known obstacles change or after `retry_interval`; with retry_interval = inf
only when a retry could succeed: in a maneuver once the aircraft is in another segment of the
plan (the known obstacles only grow, and the maneuver's connections start where they did), in a
trim also when the known obstacles change.
"""

import dataclasses
import enum
import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mi_planner.collision import PackedObstacles
from mi_planner.connections import ConnectionLibrary
from mi_planner.errors import LibraryError, PlanningError
from mi_planner.hybrid_astar import (
    HybridAStar,
    ManeuverStart,
    SearchResult,
    SearchSettings,
    TrimStart,
    Workspace,
)
from mi_planner.library import PSI, Library, rotate_z
from mi_planner.plan import (
    CALM,
    Plan,
    PlanSegment,
    Trajectory,
    maneuver_segment,
    sample_plan,
    segment_end_pose,
    segment_samples,
    trim_segment,
)
from mi_sensor.field import Field
from mi_sensor.geometry import ObstacleSet

PHI = 2  # index of phi in the eq. 1 state
PRIORITY_EARLIEST = 'earliest'
PRIORITY_T_AB = 't_ab'
TRIGGER_EXTENDED = 'extended'
TRIGGER_LITERAL = 'literal'
REPLAN_FROM_REFERENCE = 'reference'
REPLAN_FROM_FLOWN = 'flown'
ANCHOR_SEGMENT = 'segment'
ANCHOR_LIBRARY = 'library'


class DecisionKind(enum.Enum):
    """What a step did with the plan."""

    KEPT = 'kept'
    REPLANNED_FROM_TRIM = 'replanned_from_trim'
    INTERRUPTED = 'interrupted'
    FAILED = 'failed'


@dataclass(frozen=True)
class ReplannerSettings:
    """Algorithm 1 settings; lengths [m], times [s]."""

    interruption: bool = True      # False: the baseline Maneuver Automaton
    t_h: float = 2.0               # [s] least time between switches (about the 2.5 s t_ab
    #                                bound: the controller settles before the next jump)
    bumper: float = 10.0           # [m] obstacle inflation for tracking errors
    priority: str = PRIORITY_EARLIEST
    horizon: float = 250.0         # [m] plan to x + horizon (beyond the 100 m sensing range)
    replan_distance: float = 150.0  # [m] extend when the plan ends closer than this ahead
    max_connections: int = 200     # connections popped per decision at most (most of them
    #                                fail in microseconds: the target's rest collides)
    decision_budget: float = 0.08  # [s] wall time of one decision's searches (p99 target 0.1)
    retry_interval: float = 0.5    # [s] wait before retrying a failed re-plan, same obstacles
    altitude_min: float = 20.0     # [m] above the ground (NED z <= -altitude_min)
    altitude_max: float = 150.0    # [m]
    trigger: str = TRIGGER_EXTENDED  # 'extended' or the paper's 'literal' (module docstring)
    replan_from: str = REPLAN_FROM_REFERENCE  # 'reference' or 'flown' (module docstring)
    anchor: str = ANCHOR_LIBRARY   # a flown re-plan's 'library' or 'segment' (module docstring)
    deviation_replan: float = 0.0  # [m] flown: re-plan when this far off the plan (0: never)
    widen_band_to_flown: bool = False  # flown: plan from outside the altitude band (docstring)

    def __post_init__(self) -> None:
        if self.trigger not in (TRIGGER_EXTENDED, TRIGGER_LITERAL):
            raise PlanningError(f'replanner settings: trigger must be {TRIGGER_EXTENDED!r} or '
                                f'{TRIGGER_LITERAL!r}, got {self.trigger!r}')
        if self.replan_from not in (REPLAN_FROM_REFERENCE, REPLAN_FROM_FLOWN):
            raise PlanningError(f'replanner settings: replan_from must be '
                                f'{REPLAN_FROM_REFERENCE!r} or {REPLAN_FROM_FLOWN!r}, got '
                                f'{self.replan_from!r}')
        if self.anchor not in (ANCHOR_SEGMENT, ANCHOR_LIBRARY):
            raise PlanningError(f'replanner settings: anchor must be {ANCHOR_LIBRARY!r} or '
                                f'{ANCHOR_SEGMENT!r}, got {self.anchor!r}')
        if self.priority not in (PRIORITY_EARLIEST, PRIORITY_T_AB):
            raise PlanningError(f'replanner settings: priority must be {PRIORITY_EARLIEST!r} or '
                                f'{PRIORITY_T_AB!r}, got {self.priority!r}')
        if min(self.t_h, self.bumper, self.retry_interval, self.deviation_replan) < 0:
            raise PlanningError('replanner settings: t_h, bumper, retry_interval and '
                                'deviation_replan must be >= 0')
        if min(self.horizon, self.replan_distance, self.decision_budget) <= 0:
            raise PlanningError('replanner settings: horizon, replan_distance and '
                                'decision_budget must be > 0')
        if self.altitude_max <= self.altitude_min:
            raise PlanningError('replanner settings: altitude_max must exceed altitude_min')


@dataclass(frozen=True)
class Corridor:
    """The field's bounds in the core frame [m]: goal line x = goal_x, start line x = x_min,
    y in [y_min, y_max] (mi_sensor.field conventions)."""

    goal_x: float
    x_min: float
    y_min: float
    y_max: float


@dataclass(frozen=True)
class FlownState:
    """The aircraft as flown: position (3,) NED [m], heading [rad, clockwise from north] and
    the eq. 1 state (9,) [alpha beta phi theta psi u p q r] (rad, m/s, rad/s; air-relative
    alpha, beta, u)."""

    position: np.ndarray
    heading: float
    state: np.ndarray


@dataclass(frozen=True)
class Decision:
    """The outcome of one step, with what an InterruptionEvent message carries.

    plan: the plan in force after the step (None only when the initial plan failed);
    from_maneuver/from_sample: maneuver flown and the switch sample, to_maneuver/to_sample the
    connection's target (None unless an interruption was attempted or made); connection: row of
    the connection library that an INTERRUPTED decision switched through (None otherwise: the
    Monte Carlo tallies it); switch_time: sim time [s] of the switch; searches: Hybrid A* runs
    in the step; planning_time: wall time of the step's searches [s]; obstacle_ids: obstacles
    that cut the plan.
    """

    kind: DecisionKind
    time: float
    plan: Plan | None
    reason: str
    plan_id_before: int = 0
    plan_id_after: int = 0
    from_maneuver: int | None = None
    from_sample: int | None = None
    to_maneuver: int | None = None
    to_sample: int | None = None
    t_ab: float = 0.0
    connection: int | None = None
    switch_time: float | None = None
    connections_tried: int = 0
    searches: int = 0
    planning_time: float = 0.0
    obstacle_ids: tuple[int, ...] = ()

    @property
    def success(self) -> bool:
        return self.kind in (DecisionKind.REPLANNED_FROM_TRIM, DecisionKind.INTERRUPTED)


def connection_queue(connections: ConnectionLibrary, maneuver: int, sample: int,
                     clear_until: int, priority: str, limit: int) -> np.ndarray:
    """Rows of the connections out of `maneuver` at samples sample..clear_until, in the
    priority order of the module docstring, at most `limit`. Of the connections from one switch
    sample into one target maneuver only the smallest t_ab is kept (its neighbours in the
    target differ by a sample or two and would fail or succeed alike); self-connections to the
    same sample are dropped."""
    c = connections
    # in the arrays' dtype: a Python int makes searchsorted convert all K rows (ms per call)
    rows = c.leaving(c.from_maneuver.dtype.type(maneuver), sample)
    rows = rows[c.from_sample[rows] <= clear_until]
    rows = rows[~((c.to_maneuver[rows] == maneuver) & (c.to_sample[rows] == c.from_sample[rows]))]
    # best t_ab first within each (switch sample, target maneuver), then one row per pair
    rows = rows[np.lexsort((c.t_ab[rows], c.to_maneuver[rows], c.from_sample[rows]))]
    pair = np.stack([c.from_sample[rows], c.to_maneuver[rows]])
    first = np.ones(len(rows), bool)
    first[1:] = np.any(pair[:, 1:] != pair[:, :-1], axis=0)
    rows = rows[first]
    if priority == PRIORITY_EARLIEST:
        order = np.lexsort((c.t_ab[rows], c.from_sample[rows]))
    else:
        order = np.lexsort((c.from_sample[rows], c.t_ab[rows]))
    return rows[order][:limit]


class Replanner:
    """Holds the current plan and runs the decision of the module docstring every step."""

    def __init__(self, library: Library, connections: ConnectionLibrary | None,
                 corridor: Corridor, settings: ReplannerSettings = ReplannerSettings(),
                 search_settings: SearchSettings | None = None,
                 clock: Callable[[], float] = _time.perf_counter,
                 planner: HybridAStar | None = None,
                 weights: np.ndarray | None = None,
                 wind: tuple[float, float, float] = CALM) -> None:
        """connections: the eq. 1 connection library, used for interruptions only with
        settings.interruption (and for its weights). weights: eq. 1 weights (9,) for
        `replan_from='flown'`; None: the connection library's (its metadata). wind: the
        steady wind NED [m/s] the plans are made in (module docstring); still air by
        default."""
        if settings.interruption and connections is None:
            raise PlanningError('maneuver interruption needs a connection library')
        self.library_id = library.library_id  # a content hash: computed once
        if connections is not None and connections.library_id != self.library_id:
            raise LibraryError(f'connection library is for primitive library '
                               f'{connections.library_id}, not {self.library_id}')
        self.library = library
        self.connections = connections
        self.corridor = corridor
        self.wind = tuple(float(w) for w in wind)
        if len(self.wind) != 3 or not all(math.isfinite(w) for w in self.wind):
            raise PlanningError(f'wind must be 3 finite NED components [m/s], got {wind}')
        self.settings = settings
        self.clock = clock
        self.planner = planner or HybridAStar(library, search_settings or SearchSettings())
        self._plan: Plan | None = None
        self._trajectory: Trajectory | None = None
        self._next_id = 1
        self._last_switch = -math.inf
        self._cut_cache: tuple | None = None
        self._failed: tuple[float, int | None, tuple[int, int]] | None = None
        self._where = (0, 0)  # (plan id, segment index) of the step being decided
        self._searches = 0
        if weights is None and connections is not None and connections.weights is not None:
            weights = connections.weights.w
        self._weights = None if weights is None else np.array(weights, float)
        self._samples: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @property
    def plan(self) -> Plan | None:
        return self._plan

    @property
    def trajectory(self) -> Trajectory | None:
        """The current plan sampled (plan times since plan.start_time)."""
        return self._trajectory

    def set_plan(self, plan: Plan) -> None:
        """Make `plan` (built elsewhere, same library) the current plan."""
        if plan.library_id != self.library_id:
            raise LibraryError(f'plan is for library {plan.library_id}, not {self.library_id}')
        self._plan = plan
        self._trajectory = sample_plan(plan, self.library)
        self._next_id = max(self._next_id, plan.plan_id + 1)
        self._cut_cache = None
        self._failed = None

    def _workspace(self, obstacles: ObstacleSet) -> Workspace:
        s, c = self.settings, self.corridor
        return Workspace(obstacles=obstacles, bumper=s.bumper, y_min=c.y_min, y_max=c.y_max,
                         x_min=c.x_min, z_min=-s.altitude_max, z_max=-s.altitude_min,
                         wind=self.wind)

    def _install(self, segments: list[PlanSegment], now: float) -> Plan:
        end, _ = segment_end_pose(segments[-1], self.library, self.wind)
        plan = Plan(segments=tuple(segments), start_time=now, library_id=self.library_id,
                    sample_period=self.library.sample_period,
                    reaches_goal=bool(end[0] >= self.corridor.goal_x), plan_id=self._next_id,
                    wind=self.wind)
        self.set_plan(plan)
        return plan

    def _search(self, start: TrimStart | ManeuverStart, workspace: Workspace, x_now: float,
                start_time: float, deadline: float) -> SearchResult:
        x_goal = min(self.corridor.goal_x, x_now + self.settings.horizon)
        self._searches += 1
        return self.planner.search(start, workspace, x_goal, start_time=start_time,
                                   clock=self.clock, cancel=lambda: self.clock() > deadline)

    def start(self, now: float, trim: int, position: np.ndarray, heading: float,
              obstacles: ObstacleSet, why: str = 'initial plan') -> Decision:
        """Plan from trim `trim` at world position (3,) NED [m] / heading [rad] at sim time now
        (the first plan, or one from where the aircraft is; `why` says which)."""
        t0 = self.clock()
        self._searches = 0
        try:
            result = self._search(TrimStart(trim, np.asarray(position, float), heading),
                                  self._workspace(obstacles), float(position[0]), 0.0,
                                  t0 + self.settings.decision_budget)
        except PlanningError as error:
            return Decision(DecisionKind.FAILED, now, None, f'{why}: no plan ({error})',
                            searches=1, planning_time=self.clock() - t0)
        plan = self._install(list(result.segments), now)
        return Decision(DecisionKind.REPLANNED_FROM_TRIM, now, plan, why,
                        plan_id_after=plan.plan_id, searches=1,
                        planning_time=self.clock() - t0)

    def _cut(self, k: int, obstacles: ObstacleSet, revision: int | None
             ) -> tuple[int | None, tuple[int, ...]]:
        """First trajectory index >= k within the bumper of a known obstacle, and their ids."""
        key = (self._plan.plan_id, revision)
        cache = self._cut_cache
        # recheck when the plan or the obstacles changed, or the reference passed the hit
        if (revision is None or cache is None or cache[0] != key
                or (cache[1] is not None and cache[1] < k)):
            first, ids = PackedObstacles(obstacles).path_hits(self._trajectory.position[k:],
                                                              self.settings.bumper)
            self._cut_cache = (key, None if first is None else k + first, tuple(ids))
        _, first, ids = self._cut_cache
        return first, (ids if first is not None else ())

    def step(self, now: float, obstacles: ObstacleSet, revision: int | None = None,
             flown: FlownState | None = None) -> Decision:
        """One decision at sim time now [s] with the known obstacles (module docstring).

        revision: a number that changes whenever `obstacles` does (RangeSensor.revision); it
        lets the step skip re-checking an unchanged plan. None: always check. flown: the
        aircraft's state, where a re-plan starts with `replan_from='flown'` (else unused).
        """
        if self._plan is None:
            raise PlanningError('no plan: call start() first')
        plan, traj = self._plan, self._trajectory
        k = traj.index_at(now - plan.start_time)
        segment = plan.segments[int(traj.segment[k])]
        sample = int(traj.sample[k])
        cut, ids = self._cut(k, obstacles, revision)
        base = dict(time=now, plan=plan, plan_id_before=plan.plan_id,
                    plan_id_after=plan.plan_id, obstacle_ids=ids)
        x_now = float(traj.position[k, 0])
        short = (not plan.reaches_goal
                 and float(traj.position[-1, 0]) - x_now < self.settings.replan_distance)
        from_flown = flown is not None and self.settings.replan_from == REPLAN_FROM_FLOWN
        off = (float(np.linalg.norm(np.asarray(flown.position, float) - traj.position[k]))
               if from_flown and self.settings.deviation_replan > 0 else 0.0)
        if cut is None and not short and off <= self.settings.deviation_replan:
            return Decision(DecisionKind.KEPT, reason='plan clear', **base)
        literal = self.settings.trigger == TRIGGER_LITERAL
        self._where = (plan.plan_id, int(traj.segment[k]))
        if self._failed is not None and revision is not None \
                and not (literal and not segment.is_trim) and self._wait(now, revision, segment):
            return Decision(DecisionKind.KEPT, reason='re-plan failed recently; retrying later',
                            **base)
        t0 = self.clock()
        self._searches = 0
        deadline = t0 + self.settings.decision_budget
        workspace = self._workspace(obstacles)
        why = ('plan cut by obstacles' if cut is not None else 'plan horizon short' if short
               else f'{off:.1f} m off the plan')
        tried = 0
        position, heading = traj.position[k], float(traj.heading[k])
        # Samples of the current maneuver from now to its end that are clear of obstacles.
        clear_until = (None if segment.is_trim else segment.last_sample if cut is None
                       else min(segment.last_sample, sample + (cut - k) - 1))
        if from_flown:
            segment, sample, clear_until = self._anchor(flown, segment, obstacles)
            position, heading = np.asarray(flown.position, float), float(flown.heading)
            x_now = float(position[0])
            why += ' (from the flown state)'
            if self.settings.widen_band_to_flown:
                z = float(position[2])
                workspace = dataclasses.replace(workspace, z_min=min(workspace.z_min, z),
                                                z_max=max(workspace.z_max, z))
        if segment.is_trim:
            start = TrimStart(segment.primitive_id, position, heading)
            try:
                result = self._search(start, workspace, x_now, 0.0, deadline)
                new = self._install(list(result.segments), now)
                return self._done(DecisionKind.REPLANNED_FROM_TRIM, base, new, t0,
                                  f'{why}: re-planned from trim {segment.name}')
            except PlanningError as error:
                return self._fail(base, t0, revision, f'{why}: no plan from the trim ({error})')
        last = segment.last_sample
        # literal: only a cut in the rest of the current maneuver fires (module docstring)
        if (cut is not None and self.settings.interruption
                and now - self._last_switch > self.settings.t_h
                and not (literal and clear_until >= last)):
            decision, tried = self._interrupt(segment, sample, clear_until, workspace, x_now,
                                              now, deadline, base, t0)
            if decision is not None:
                return decision
        if clear_until < last:
            return self._fail(base, t0, revision,
                              f'{why}: the rest of maneuver {segment.name} collides and no '
                              f'connection gave a plan', tried, segment, sample)
        if last < self.library.maneuvers[segment.primitive_id].samples - 1:
            # The segment is the prefix of an interrupted maneuver: it ends at a switch, not in
            # its end trim, so there is no trim to re-plan from until the next segment.
            return self._fail(base, t0, revision,
                              f'{why}: maneuver {segment.name} ends at a switch (sample {last}), '
                              'not in a trim; no re-plan before the next maneuver', tried,
                              segment, sample)
        prefix = maneuver_segment(self.library, segment.primitive_id, sample, last, 0.0,
                                  segment.origin, segment.heading)
        end, end_heading = segment_end_pose(prefix, self.library, self.wind)
        try:
            result = self._search(TrimStart(segment.end_trim, end, end_heading), workspace,
                                  x_now, prefix.duration, deadline)
        except PlanningError as error:
            return self._fail(base, t0, revision, f'{why}: no plan from the end of maneuver '
                              f'{segment.name} ({error})', tried, segment, sample)
        segments = ([prefix] if prefix.duration > 0 else []) + list(result.segments)
        new = self._install(segments, now)
        return self._done(DecisionKind.REPLANNED_FROM_TRIM, base, new, t0,
                          f'{why}: re-planned from the end of maneuver {segment.name}',
                          connections_tried=tried)

    def _interrupt(self, segment: PlanSegment, sample: int, clear_until: int,
                   workspace: Workspace, x_now: float, now: float, deadline: float, base: dict,
                   t0: float) -> tuple[Decision | None, int]:
        """Algorithm 1 lines 6-13: the first connection whose search succeeds, or None."""
        c, lib = self.connections, self.library
        m = lib.maneuvers[segment.primitive_id]
        tried = 0
        if self.settings.trigger == TRIGGER_LITERAL:
            clear_until = min(clear_until, sample)  # a switch now only (module docstring)
        for row in connection_queue(c, segment.primitive_id, sample, clear_until,
                                    self.settings.priority, self.settings.max_connections):
            if self.clock() > deadline:
                break
            tried += 1
            i, b, j = int(c.from_sample[row]), int(c.to_maneuver[row]), int(c.to_sample[row])
            # Frame of b in the world: the current frame composed with the splice, moved by
            # the wind between b's time 0 and the switch (module docstring: Wind).
            origin = np.empty(3)
            origin[:2] = segment.origin[:2] + rotate_z(segment.heading, c.translation[row, :2])
            origin[2] = segment.origin[2] + c.translation[row, 2]
            if any(self.wind):
                target = lib.maneuvers[b].time
                origin += np.asarray(self.wind) * float(
                    (m.time[i] - m.time[0]) - (target[j] - target[0]))
            heading = segment.heading + float(c.yaw[row])
            switch_after = float(m.time[i] - m.time[sample])
            start = ManeuverStart(b, j, origin, heading, float(c.t_ab[row]))
            try:
                result = self._search(start, workspace, x_now, switch_after, deadline)
            except PlanningError:
                continue
            prefix = ([maneuver_segment(lib, m.id, sample, i, 0.0, segment.origin,
                                        segment.heading)] if i > sample else [])
            new = self._install(prefix + list(result.segments), now)
            self._last_switch = now + switch_after
            decision = self._done(
                DecisionKind.INTERRUPTED, base, new, t0,
                f'plan cut by obstacles: switched from {m.name}[{i}] to '
                f'{lib.maneuvers[b].name}[{j}] (t_ab {c.t_ab[row]:.2f} s)',
                from_maneuver=m.id, from_sample=i, to_maneuver=b, to_sample=j,
                t_ab=float(c.t_ab[row]), connection=int(row), switch_time=now + switch_after,
                connections_tried=tried)
            return decision, tried
        return None, tried

    def _sample_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every trim (sample -1) and maneuver sample of the library: primitive (N,), sample
        (N,), eq. 1 state (N, 9), in that order."""
        if self._samples is None:
            lib = self.library
            n_trims = len(lib.trims)
            primitive = [np.arange(n_trims)] + [np.full(m.samples, m.id) for m in lib.maneuvers]
            sample = [np.full(n_trims, -1)] + [np.arange(m.samples) for m in lib.maneuvers]
            states = [np.array([t.x9 for t in lib.trims], float).reshape(-1, 9)]
            states += [np.asarray(m.state, float) for m in lib.maneuvers]
            self._samples = (np.concatenate(primitive), np.concatenate(sample),
                             np.concatenate(states))
        return self._samples

    def _eq1_distance(self, flown: np.ndarray, states: np.ndarray) -> np.ndarray:
        """||w * (x_flown - x)|| (N,) [s] of eq. 1, psi left out, phi wrapped."""
        if self._weights is None:
            raise PlanningError("replan_from 'flown' needs the eq. 1 weights (a connection "
                                'library with weights metadata, or weights=)')
        w = np.where(np.isfinite(self._weights), self._weights, 0.0)
        w[PSI] = 0.0
        d = np.asarray(flown, float)[None, :] - states
        d[:, PHI] = (d[:, PHI] + math.pi) % (2 * math.pi) - math.pi
        return np.linalg.norm(d * w, axis=1)

    def _anchor(self, flown: FlownState, segment: PlanSegment, obstacles: ObstacleSet
                ) -> tuple[PlanSegment, int, int | None]:
        """The re-plan's current segment, sample and last clear sample (None in a trim) from
        the flown state (module docstring: 'flown')."""
        lib = self.library
        primitive, sample, states = self._sample_table()
        trims = len(lib.trims)
        if segment.is_trim:
            own = np.array([segment.primitive_id])
        else:
            offset = trims + sum(m.samples for m in lib.maneuvers[:segment.primitive_id])
            own = offset + np.arange(segment.first_sample, segment.last_sample + 1)
        wide = self.settings.interruption and self.settings.anchor == ANCHOR_LIBRARY
        candidates = np.concatenate([own, np.arange(len(primitive))]) if wide else own
        best = int(candidates[int(np.argmin(self._eq1_distance(flown.state,
                                                               states[candidates])))])
        position = np.asarray(flown.position, float)
        if best < trims:
            return (trim_segment(lib, int(primitive[best]), 0.0, 0.0, position,
                                 float(flown.heading)), 0, None)
        m, s = lib.maneuvers[int(primitive[best])], int(sample[best])
        last = (segment.last_sample if not segment.is_trim and m.id == segment.primitive_id
                else m.samples - 1)
        heading = float(flown.heading) - float(m.heading[s])
        origin = np.empty(3)
        origin[:2] = position[:2] - rotate_z(heading, m.position[s, :2])
        origin[2] = position[2] - m.position[s, 2]
        if any(self.wind):  # the frame at the maneuver's time 0 (module docstring: Wind)
            origin -= np.asarray(self.wind) * float(m.time[s] - m.time[0])
        anchored = maneuver_segment(lib, m.id, s, last, 0.0, origin, heading)
        placed = segment_samples(anchored, lib, self.wind)[0]
        first, _ = PackedObstacles(obstacles).path_hits(placed, self.settings.bumper)
        return anchored, s, last if first is None else s + first - 1

    def _done(self, kind: DecisionKind, base: dict, plan: Plan, t0: float, reason: str,
              **fields) -> Decision:
        return Decision(kind, reason=reason, planning_time=self.clock() - t0,
                        searches=self._searches,
                        **{**base, 'plan': plan, 'plan_id_after': plan.plan_id}, **fields)

    def _wait(self, now: float, revision: int, segment: PlanSegment) -> bool:
        """Whether to keep the plan instead of retrying the failed re-plan (module docstring).

        retry_interval = inf: the known obstacles only grow (the sensor forgets nothing), so in
        the same maneuver segment of the same plan a retry meets the same starts with more
        obstacles and waits for the next segment; in a trim it waits while the known obstacles
        are the same."""
        when, failed_revision, where = self._failed
        if math.isinf(self.settings.retry_interval):
            return where == self._where and (failed_revision == revision or not segment.is_trim)
        return failed_revision == revision and now - when < self.settings.retry_interval

    def _fail(self, base: dict, t0: float, revision: int | None, reason: str, tried: int = 0,
              segment: PlanSegment | None = None, sample: int | None = None) -> Decision:
        self._failed = (base['time'], revision, self._where)
        extra = {}
        if tried and segment is not None:
            extra = dict(from_maneuver=segment.primitive_id, from_sample=sample)
        return Decision(DecisionKind.FAILED, reason=reason, planning_time=self.clock() - t0,
                        connections_tried=tried, searches=self._searches, **base, **extra)


def corridor_of(field: Field) -> Corridor:
    """The Corridor of an mi_sensor.field.Field."""
    x_min, y_min, x_max, y_max = field.corridor
    return Corridor(goal_x=x_max, x_min=x_min, y_min=y_min, y_max=y_max)

