"""A Maneuver Automaton plan: placed primitives, and its sampling into a reference trajectory.

A plan is a sequence of segments flown back to back. Each segment is one primitive placed in the
world by the symmetry group (`library.place`): world = origin + Rz(heading) relative, NED [m],
headings clockwise from north [rad]. A TRIM segment holds trim `primitive_id` for `duration` and
covers its own samples 0..last_sample at the library sample period; a MANEUVER or FIGHTER segment
flies library samples first_sample..last_sample of maneuver `primitive_id` (first_sample > 0 when
it was entered through a connection, then `t_ab` is that connection's eq. 1 distance). Segment
times are plan times [s] since `Plan.start_time` (the sim time at plan time 0), as in
mi_interfaces/MotionPlan. Pure data and functions: no ROS, no I/O.

Wind: primitives are flown relative to the air mass, which moves at the steady wind w (NED
[m/s], `Plan.wind`; the turbulence is not known to the planner). A segment's frame drifts with
it: sample k lies at world = origin + Rz(heading) relative_k + w t_k, t_k [s] the time of sample
k since the primitive's sample 0 (`sample_times`), so `origin` is where the frame is at the
primitive's time 0 (for a segment entered at first_sample > 0, a time before the segment
starts). Headings and the eq. 1 states (air-relative alpha, beta, u) stay those of the library.
In still air (w = 0) nothing is added and every number is the library's placement, bit for bit.
"""

from dataclasses import dataclass

import numpy as np

from mi_planner.library import KIND_FIGHTER, PSI, Library, place

CALM = (0.0, 0.0, 0.0)  # [m/s] still air
TRIM = 0       # PrimitiveSegment.TRIM
MANEUVER = 1   # PrimitiveSegment.MANEUVER
FIGHTER = 2    # PrimitiveSegment.FIGHTER


@dataclass(frozen=True)
class PlanSegment:
    """One placed primitive (module docstring). origin (3,) NED [m], heading [rad], times [s]."""

    kind: int
    primitive_id: int
    name: str
    first_sample: int
    last_sample: int
    start_time: float
    duration: float
    origin: np.ndarray
    heading: float
    start_trim: int
    end_trim: int
    t_ab: float = 0.0

    @property
    def end_time(self) -> float:
        """Plan time at which the segment ends [s]."""
        return self.start_time + self.duration

    @property
    def is_trim(self) -> bool:
        return self.kind == TRIM


@dataclass(frozen=True)
class Plan:
    """Segments in flight order; `start_time` is the sim time [s] of plan time 0.

    reaches_goal: the plan ends past the field's goal line; plan_id: set by the replanner;
    wind: the steady wind NED [m/s] the segments drift with (module docstring).
    """

    segments: tuple[PlanSegment, ...]
    start_time: float
    library_id: str
    sample_period: float
    reaches_goal: bool
    plan_id: int = 0
    wind: tuple[float, float, float] = CALM

    @property
    def duration(self) -> float:
        """Plan time of the last segment's end [s]."""
        return self.segments[-1].end_time if self.segments else 0.0


@dataclass(frozen=True)
class Trajectory:
    """A plan sampled at the library sample period (the reference the controller tracks).

    time (N,) plan time [s]; position (N, 3) world NED [m]; heading (N,) world [rad, unwrapped];
    state (N, 9) eq. 1 state with psi = world heading; controls (N, 4) feed-forward;
    segment (N,) index into plan.segments; sample (N,) library sample index in that primitive.
    A junction sample belongs to the segment that starts there.
    """

    time: np.ndarray
    position: np.ndarray
    heading: np.ndarray
    state: np.ndarray
    controls: np.ndarray
    segment: np.ndarray
    sample: np.ndarray
    sample_period: float

    def __len__(self) -> int:
        return len(self.time)

    def index_at(self, plan_time: float) -> int:
        """Index of the sample at or just before plan time [s], clipped to the trajectory."""
        k = int(np.floor((plan_time - self.time[0]) / self.sample_period + 1e-6))
        return min(max(k, 0), len(self.time) - 1)


def trim_segment(library: Library, trim_id: int, start_time: float, duration: float,
                 origin: np.ndarray, heading: float) -> PlanSegment:
    """A TRIM segment holding `trim_id` for duration [s] (rounded to whole sample periods)."""
    n = int(round(duration / library.sample_period))
    return PlanSegment(kind=TRIM, primitive_id=trim_id, name=library.trims[trim_id].name,
                       first_sample=0, last_sample=n, start_time=start_time,
                       duration=n * library.sample_period, origin=np.asarray(origin, float),
                       heading=float(heading), start_trim=trim_id, end_trim=trim_id)


def maneuver_segment(library: Library, maneuver_id: int, first_sample: int, last_sample: int,
                     start_time: float, origin: np.ndarray, heading: float,
                     t_ab: float = 0.0) -> PlanSegment:
    """A MANEUVER (or FIGHTER) segment flying samples first..last of `maneuver_id`; the frame of
    the maneuver is placed at origin (3,) [m] with heading [rad]."""
    m = library.maneuvers[maneuver_id]
    return PlanSegment(kind=FIGHTER if m.kind == KIND_FIGHTER else MANEUVER,
                       primitive_id=maneuver_id, name=m.name, first_sample=first_sample,
                       last_sample=last_sample, start_time=start_time,
                       duration=float(m.time[last_sample] - m.time[first_sample]),
                       origin=np.asarray(origin, float), heading=float(heading),
                       start_trim=m.start_trim, end_trim=m.end_trim, t_ab=t_ab)


def sample_times(segment: PlanSegment, library: Library, k: np.ndarray) -> np.ndarray:
    """Time [s] of the segment's primitive samples k (n,) since the primitive's sample 0."""
    if segment.is_trim:
        return k * library.sample_period
    m = library.maneuvers[segment.primitive_id]
    return m.time[k] - m.time[0]


def drift(position: np.ndarray, wind: tuple[float, float, float], t: np.ndarray
          ) -> np.ndarray:
    """World positions (n, 3) NED [m] displaced by wind [m/s] x t (n,) [s]; in still air the
    positions themselves (nothing added: still-air numbers stay bit-identical)."""
    if not any(wind):
        return position
    return position + np.asarray(wind, float) * np.asarray(t, float)[:, np.newaxis]


def segment_samples(segment: PlanSegment, library: Library, wind: tuple = CALM
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """World positions (n, 3), world headings (n,), eq. 1 states (n, 9) and controls (n, 4) of
    the segment's samples first..last, its frame drifting with wind NED [m/s]."""
    if segment.is_trim:
        trim = library.trims[segment.primitive_id]
        k = np.arange(segment.first_sample, segment.last_sample + 1)
        rel_pos, rel_heading = trim.motion(k * library.sample_period)
        state = np.tile(trim.x9, (len(k), 1))
        controls = np.tile(trim.controls, (len(k), 1))
    else:
        m = library.maneuvers[segment.primitive_id]
        k = slice(segment.first_sample, segment.last_sample + 1)
        rel_pos, rel_heading = m.position[k], m.heading[k]
        state, controls = m.state[k].copy(), m.controls[k]
    position, heading = place(segment.origin, segment.heading, rel_pos, rel_heading)
    position = drift(position, wind, sample_times(
        segment, library, np.arange(segment.first_sample, segment.last_sample + 1)))
    state[:, PSI] = heading
    return position, heading, state, controls


def segment_end_pose(segment: PlanSegment, library: Library, wind: tuple = CALM
                     ) -> tuple[np.ndarray, float]:
    """World position (3,) [m] and heading [rad] of the segment's last sample (frame drifting
    with wind NED [m/s])."""
    if segment.is_trim:
        rel_pos, rel_heading = library.trims[segment.primitive_id].motion(
            np.array([segment.last_sample * library.sample_period]))
    else:
        m = library.maneuvers[segment.primitive_id]
        rel_pos = m.position[segment.last_sample:segment.last_sample + 1]
        rel_heading = m.heading[segment.last_sample:segment.last_sample + 1]
    position, heading = place(segment.origin, segment.heading, rel_pos, rel_heading)
    position = drift(position, wind, sample_times(segment, library,
                                                  np.array([segment.last_sample])))
    return position[0], float(heading[0])


def sample_plan(plan: Plan, library: Library) -> Trajectory:
    """The reference trajectory of a plan (see `Trajectory`); junction samples appear once."""
    parts = []
    last = len(plan.segments) - 1
    for index, segment in enumerate(plan.segments):
        position, heading, state, controls = segment_samples(segment, library, plan.wind)
        samples = np.arange(segment.first_sample, segment.last_sample + 1)
        n = len(samples) if index == last else len(samples) - 1
        time = segment.start_time + np.arange(n) * library.sample_period
        parts.append((time, position[:n], heading[:n], state[:n], controls[:n],
                      np.full(n, index), samples[:n]))
    time, position, heading, state, controls, segment, sample = (
        np.concatenate(c) for c in zip(*parts, strict=True))
    heading = np.unwrap(heading)  # segment frames are placed with wrapped headings
    state[:, PSI] = heading
    return Trajectory(time, position, heading, state, controls, segment, sample,
                      library.sample_period)


def junction_gaps(plan: Plan, library: Library) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """At every junction: position jump [m], heading jump [rad] and time gap [s] between a
    segment's end and the next segment's start (all ~0 for a well-formed plan)."""
    jumps, turns, gaps = [], [], []
    for a, b in zip(plan.segments[:-1], plan.segments[1:], strict=True):
        end, end_heading = segment_end_pose(a, library, plan.wind)
        start, start_heading, _, _ = segment_samples(
            PlanSegment(**{**b.__dict__, 'last_sample': b.first_sample}), library, plan.wind)
        jumps.append(float(np.linalg.norm(start[0] - end)))
        turns.append(abs(float(np.angle(np.exp(1j * (start_heading[0] - end_heading))))))
        gaps.append(b.start_time - a.end_time)
    return np.array(jumps), np.array(turns), np.array(gaps)


@dataclass(frozen=True)
class AircraftPose:
    """World position (3,) NED [m] and heading [rad, clockwise from north]."""

    position: np.ndarray
    heading: float


def reference_pose(trajectory: Trajectory, plan_time: float) -> AircraftPose:
    """The reference pose at plan time [s], interpolated between samples (held at the ends)."""
    t = trajectory.time
    if plan_time <= t[0] or plan_time >= t[-1] or len(t) < 2:
        k = 0 if plan_time <= t[0] else len(t) - 1
        return AircraftPose(trajectory.position[k].copy(), float(trajectory.heading[k]))
    # np.interp's formula on the bracketing samples, column by column in Python floats (the
    # same IEEE operations as on arrays, without their overhead: the harness calls this twice
    # a step)
    k = min(int(np.searchsorted(t, plan_time, side='right')) - 1, len(t) - 2)
    t0, t1 = t[k:k + 2].tolist()
    (x0, y0, z0), (x1, y1, z1) = trajectory.position[k:k + 2].tolist()
    h0, h1 = trajectory.heading[k:k + 2].tolist()
    dt, since = t1 - t0, plan_time - t0
    return AircraftPose(np.array([(x1 - x0) / dt * since + x0, (y1 - y0) / dt * since + y0,
                                  (z1 - z0) / dt * since + z0]), (h1 - h0) / dt * since + h0)
