"""What a recorded flight did: the bag's state, plan, interruption and tracking topics read back,
checked against the true obstacle field, summarised (no rclpy: messages are decoded with the
bag's typestore).

The flight ends at the first of: the goal line crossed (x north >= field length), a true obstacle
of the field hit by the flown path (continuous check between states, no bumper), the ground
reached (altitude <= 0), or the last recorded state (`max time` when the run was cut there, or
`stopped` otherwise). Everything after the end (the graph flies on while it is being stopped) is
left out of the numbers, so the outcome does not depend on how fast the stop was.

Frames: paths are world NED [m] (the bag's ENU converted with mi_common.frames); times are sim
times [s] from the header stamps.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from mi_bringup.bag_io import BagError, project_typestore, read_messages
from mi_common.fileio import atomic_write
from mi_common.frames import enu_to_ned
from mi_sensor.field import Field
from mi_sensor.geometry import ObstacleSet

STATE_TOPIC = '/aircraft/state'
PLAN_TOPIC = '/plan'
EVENT_TOPIC = '/interruptions'
TRACKING_TOPIC = '/tracking_error'
FLIGHT_TOPICS = (STATE_TOPIC, PLAN_TOPIC, EVENT_TOPIC, TRACKING_TOPIC)
END_REASONS = ('crossed', 'collision', 'ground', 'max time', 'stopped')


@dataclass(frozen=True)
class RecordedPlan:
    """One /plan message: id, stamp [s], primitive ids of its segments, reference path NED."""

    plan_id: int
    time: float
    primitives: tuple[int, ...]
    path: np.ndarray  # (M, 3) NED [m]


@dataclass(frozen=True)
class RecordedEvent:
    """One /interruptions message (the fields that identify a decision) and its stamp [s]."""

    time: float
    success: bool
    plan_id_before: int
    plan_id_after: int
    from_primitive: int
    from_sample: int
    to_primitive: int
    to_sample: int

    def key(self) -> tuple:
        """What a replay must reproduce exactly."""
        return (round(self.time, 6), self.success, self.plan_id_before, self.plan_id_after,
                self.from_primitive, self.from_sample, self.to_primitive, self.to_sample)


@dataclass(frozen=True)
class FlightRecord:
    """The flight topics of a bag: states (steps (N,), times (N,) [s], path (N, 3) NED [m]),
    plans and events in bag order, tracking error norms (T,) [m] at the distinct times (T,) [s]
    (one per state answered), and the
    message count of every topic in the bag."""

    steps: np.ndarray
    times: np.ndarray
    path: np.ndarray
    plans: tuple[RecordedPlan, ...]
    events: tuple[RecordedEvent, ...]
    tracking_times: np.ndarray
    tracking_errors: np.ndarray
    counts: dict[str, int]

    def by_step(self) -> np.ndarray:
        """Indices of the states in step order, one per step (lockstep re-offers state 0 until
        every node has answered it, so the bag may hold it more than once)."""
        order = np.argsort(self.steps, kind='stable')
        return order[np.diff(self.steps[order], prepend=-1) > 0]


@dataclass(frozen=True)
class FlightOutcome:
    """The flight up to its end (module docstring). distance: path length flown [m];
    progress: x north reached [m]; interruptions: successful InterruptionEvents;
    interruption_points (I, 3) NED [m]: the flown position at each; mean_tracking_error [m]:
    mean of /tracking_error norms (nan without any); collided_with: true obstacle ids."""

    crossed: bool
    reason: str
    end_step: int
    end_time: float
    distance: float
    progress: float
    interruptions: int
    plans: int
    mean_tracking_error: float
    collided_with: tuple[int, ...]
    interruption_points: np.ndarray

    def summary(self) -> dict:
        """JSON-ready numbers (no arrays)."""
        data = asdict(self)
        data['collided_with'] = list(self.collided_with)
        data['interruption_points'] = np.round(self.interruption_points, 3).tolist()
        if not math.isfinite(self.mean_tracking_error):
            data['mean_tracking_error'] = None
        return data


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _ned(point) -> np.ndarray:
    return enu_to_ned(np.array([point.x, point.y, point.z]))


def load_flight(bag: str | os.PathLike) -> FlightRecord:
    """Decode the flight topics of `bag` (BagError when it has no /aircraft/state)."""
    store = project_typestore()
    counts: dict[str, int] = {}
    steps, times, path, plans, events, tracking = [], [], [], [], [], []
    for topic, msgtype, _, data in read_messages(bag):
        counts[topic] = counts.get(topic, 0) + 1
        if topic not in FLIGHT_TOPICS:
            continue
        msg = store.deserialize_cdr(data, msgtype)
        if topic == STATE_TOPIC:
            steps.append(msg.step)
            times.append(_seconds(msg.header.stamp))
            path.append(_ned(msg.position))
        elif topic == PLAN_TOPIC:
            points = np.array([_ned(s.position) for s in msg.samples]).reshape(-1, 3)
            plans.append(RecordedPlan(msg.plan_id, _seconds(msg.header.stamp),
                                      tuple(s.primitive_id for s in msg.segments), points))
        elif topic == EVENT_TOPIC:
            events.append(RecordedEvent(_seconds(msg.header.stamp), bool(msg.success),
                                        msg.plan_id_before, msg.plan_id_after,
                                        msg.from_primitive, msg.from_sample, msg.to_primitive,
                                        msg.to_sample))
        else:
            tracking.append((_seconds(msg.header.stamp), msg.position_error_norm))
    if not steps:
        raise BagError(f'bag {bag} holds no {STATE_TOPIC} message')
    # one per state: a re-offered state 0 may have been answered more than once
    track = np.array(sorted(dict(tracking).items()), dtype=float).reshape(-1, 2)
    return FlightRecord(np.array(steps, dtype=np.int64), np.array(times), np.array(path),
                        tuple(plans), tuple(events), track[:, 0], track[:, 1], counts)


def assess(record: FlightRecord, field: Field, max_time: float = math.inf) -> FlightOutcome:
    """The outcome of the recorded flight over `field` (module docstring); max_time [s] is the
    run's limit, naming the end of a flight cut there."""
    order = record.by_step()
    path, times, steps = record.path[order], record.times[order], record.steps[order]
    candidates = []  # (index, reason, obstacle ids)
    crossed = np.flatnonzero(path[:, 0] >= field.length)
    if crossed.size:
        candidates.append((int(crossed[0]), 'crossed', ()))
    obstacles = field.obstacle_set()
    hit = obstacles.first_collision(path, 0.0)
    if hit is not None:
        piece = path[max(hit - 1, 0):hit + 1]
        ids = tuple(o.id for o in field.obstacles
                    if ObstacleSet([o]).first_collision(piece, 0.0) is not None)
        candidates.append((hit, 'collision', ids))
    ground = np.flatnonzero(-path[:, 2] <= 0.0)
    if ground.size:
        candidates.append((int(ground[0]), 'ground', ()))
    if candidates:
        end, reason, ids = min(candidates, key=lambda c: c[0])
    else:
        end, ids = len(path) - 1, ()
        reason = 'max time' if times[end] >= max_time - 1e-9 else 'stopped'
    end_time = float(times[end])
    flown = path[:end + 1]
    successes = [e for e in record.events if e.success and e.time <= end_time + 1e-9]
    points = np.array([flown[min(int(np.searchsorted(times[:end + 1], e.time)), end)]
                       for e in successes]).reshape(-1, 3)
    tracked = record.tracking_errors[record.tracking_times <= end_time + 1e-9]
    return FlightOutcome(
        crossed=reason == 'crossed', reason=reason, end_step=int(steps[end]),
        end_time=end_time,
        distance=float(np.linalg.norm(np.diff(flown, axis=0), axis=1).sum()),
        progress=float(np.clip(flown[:, 0].max(), 0.0, None)),
        interruptions=len(successes),
        plans=sum(1 for p in record.plans if p.time <= end_time + 1e-9),
        mean_tracking_error=float(tracked.mean()) if tracked.size else math.nan,
        collided_with=ids, interruption_points=points)


def describe(outcome: FlightOutcome) -> str:
    """One line: e.g. `crossed the goal line after 768.2 m (35.1 s), 1 interruption, ...`."""
    how = {'crossed': 'crossed the goal line',
           'collision': f'hit obstacle {", ".join(map(str, outcome.collided_with))}',
           'ground': 'hit the ground', 'max time': 'did not cross (time limit)',
           'stopped': 'did not cross (stopped)'}[outcome.reason]
    error = (f'{outcome.mean_tracking_error:.2f} m' if math.isfinite(outcome.mean_tracking_error)
             else 'n/a')
    plural = '' if outcome.interruptions == 1 else 's'
    return (f'{how} after {outcome.distance:.1f} m flown ({outcome.end_time:.1f} s, x '
            f'{outcome.progress:.1f} m), {outcome.interruptions} interruption{plural}, '
            f'{outcome.plans} plans, mean tracking error {error}')


def write_summary(outcome: FlightOutcome, run: dict, json_path: Path, md_path: Path) -> None:
    """The outcome and the run's settings `run` as JSON and as a short markdown page."""
    data = {'run': run, 'outcome': outcome.summary()}
    text = json.dumps(data, indent=2, sort_keys=True) + '\n'
    atomic_write(json_path, lambda f: f.write(text.encode()), overwrite=True)
    lines = [f'# Flight {run.get("name", "")}', '', describe(outcome), '', '| setting | value |',
             '| --- | --- |']
    lines += [f'| {k} | {v} |' for k, v in sorted(run.items())]
    lines += ['', '| outcome | value |', '| --- | --- |']
    lines += [f'| {k} | {v} |' for k, v in outcome.summary().items()
              if k != 'interruption_points']
    page = '\n'.join(lines) + '\n'
    atomic_write(md_path, lambda f: f.write(page.encode()), overwrite=True)
