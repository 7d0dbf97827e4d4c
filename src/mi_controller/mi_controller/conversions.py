"""Controller values <-> ROS messages (MotionPlan in; TrackingError out).

Positions and velocities go between ENU and NED through mi_common.frames; the named aerospace
angles and rates of the messages (roll, pitch, heading, alpha, beta, *_rate) already have the
NED/FRD meaning the core uses. AircraftState, ControlSurfaces and time stamps are the codec's,
mi_common.conversions.
"""

import numpy as np
from geometry_msgs.msg import Vector3

from mi_common.catalogue import KIND_FIGHTER, PrimitiveCatalogue
from mi_common.conversions import first_nonfinite, time_msg
from mi_common.errors import InvalidMessageError
from mi_common.frames import enu_to_ned, ned_to_enu
from mi_controller.controller import TrackingError
from mi_controller.reference import Reference
from mi_interfaces.msg import MotionPlan, PrimitiveSegment
from mi_interfaces.msg import TrackingError as TrackingErrorMsg

MAX_PLAN_SAMPLES = 200_000  # 2000 s of reference at the library's 10 ms: larger is refused
MAX_PLAN_SEGMENTS = 10_000
SEGMENT_FIELDS = ('start_time', 'duration', 'origin.x', 'origin.y', 'origin.z', 'heading',
                  'connection_t_ab')
SAMPLE_FIELDS = ('time', 'position.x', 'position.y', 'position.z', 'alpha', 'beta', 'roll',
                 'pitch', 'heading', 'u', 'roll_rate', 'pitch_rate', 'yaw_rate', 'elevator',
                 'aileron', 'rudder', 'throttle')


def check_plan_msg(msg: MotionPlan) -> None:
    """Raise InvalidMessageError naming the field when a MotionPlan is not self-consistent.

    Checks sizes (2..MAX_PLAN_SAMPLES samples, 1..MAX_PLAN_SEGMENTS segments), finiteness,
    strictly increasing sample times, and that every sample names an existing segment and a
    library sample within that segment's [first_sample, last_sample]. Whether the primitives and
    samples exist in the library is check_plan_library's.
    """
    n, m = len(msg.samples), len(msg.segments)
    if not 2 <= n <= MAX_PLAN_SAMPLES:
        raise InvalidMessageError('samples', f'{n} samples, expected 2..{MAX_PLAN_SAMPLES}')
    if not 1 <= m <= MAX_PLAN_SEGMENTS:
        raise InvalidMessageError('segments', f'{m} segments, expected 1..{MAX_PLAN_SEGMENTS}')
    if not (np.isfinite(msg.sample_period) and msg.sample_period > 0):
        raise InvalidMessageError('sample_period', f'{msg.sample_period} is not a positive '
                                                   'period')
    for i, segment in enumerate(msg.segments):
        name = first_nonfinite(segment, SEGMENT_FIELDS)
        if name is not None:
            raise InvalidMessageError(f'segments.{name}', f'segments[{i}] not finite')
        if segment.first_sample > segment.last_sample:
            raise InvalidMessageError('segments.first_sample', f'segments[{i}] runs from '
                                      f'sample {segment.first_sample} to {segment.last_sample}')
    for k, sample in enumerate(msg.samples):
        name = first_nonfinite(sample, SAMPLE_FIELDS)
        if name is not None:
            raise InvalidMessageError(f'samples.{name}', f'samples[{k}] not finite')
    index = np.array([s.segment for s in msg.samples])
    bad = np.flatnonzero(index >= m)
    if bad.size:
        raise InvalidMessageError('samples.segment', f'samples[{bad[0]}] names segment '
                                  f'{index[bad[0]]} of a {m}-segment plan')
    sample = np.array([s.sample for s in msg.samples])
    first = np.array([s.first_sample for s in msg.segments])[index]
    last = np.array([s.last_sample for s in msg.segments])[index]
    bad = np.flatnonzero((sample < first) | (sample > last))
    if bad.size:
        k = bad[0]
        raise InvalidMessageError('samples.sample', f'samples[{k}] names sample {sample[k]}, '
                                  f'outside {first[k]}..{last[k]} of segment {index[k]}')
    bad = np.flatnonzero(np.diff([s.time for s in msg.samples]) <= 0)
    if bad.size:
        raise InvalidMessageError('samples.time', f'samples[{bad[0] + 1}].time does not '
                                                  'increase')


def check_plan_library(msg: MotionPlan, catalogue: PrimitiveCatalogue) -> None:
    """Raise InvalidMessageError naming the field when a MotionPlan is of another library or
    names a primitive or samples its library does not have.

    Checks the plan's `library_id`, then every segment: kind TRIM, MANEUVER or FIGHTER; a trim
    id below the trim count, starting and ending in itself (a trim is held as long as the plan
    says, so any sample count); a maneuver id of the library, of the segment's kind, with
    last_sample inside the maneuver and its start and end trims. The samples' indices inside
    the segments are check_plan_msg's.
    """
    if msg.library_id != catalogue.library_id:
        raise InvalidMessageError('library_id', f'plan of library {msg.library_id!r}, expected '
                                                f'{catalogue.library_id!r}')
    for i, s in enumerate(msg.segments):
        if s.kind == PrimitiveSegment.TRIM:
            if s.primitive_id >= catalogue.trim_count:
                raise InvalidMessageError('segments.primitive_id', f'segments[{i}] names trim '
                                          f'{s.primitive_id} of {catalogue.trim_count}')
            trims = (s.primitive_id, s.primitive_id)
        elif s.kind in (PrimitiveSegment.MANEUVER, PrimitiveSegment.FIGHTER):
            n = len(catalogue.maneuver_kinds)
            if s.primitive_id >= n:
                raise InvalidMessageError('segments.primitive_id', f'segments[{i}] names '
                                          f'maneuver {s.primitive_id} of {n}')
            fighter = catalogue.maneuver_kinds[s.primitive_id] == KIND_FIGHTER
            if fighter != (s.kind == PrimitiveSegment.FIGHTER):
                raise InvalidMessageError('segments.kind', f'segments[{i}]: maneuver '
                                          f'{s.primitive_id} is of kind '
                                          f'{catalogue.maneuver_kinds[s.primitive_id]}')
            samples = catalogue.maneuver_samples[s.primitive_id]
            if s.last_sample >= samples:
                raise InvalidMessageError('segments.last_sample', f'segments[{i}] flies to '
                                          f'sample {s.last_sample} of maneuver '
                                          f'{s.primitive_id}, which has {samples}')
            trims = catalogue.maneuver_trims[s.primitive_id]
        else:
            raise InvalidMessageError('segments.kind', f'segments[{i}] has kind {s.kind}')
        if (s.start_trim, s.end_trim) != trims:
            raise InvalidMessageError('segments.start_trim', f'segments[{i}] runs from trim '
                                      f'{s.start_trim} to {s.end_trim}, the library\'s '
                                      f'primitive from {trims[0]} to {trims[1]}')


def reference_from_msg(msg: MotionPlan) -> Reference:
    """The reference trajectory a MotionPlan carries (plan time, NED positions); raises
    InvalidMessageError naming the field of a plan that fails check_plan_msg."""
    check_plan_msg(msg)
    samples = msg.samples
    time = np.array([s.time for s in samples])
    position = enu_to_ned(np.array([[s.position.x, s.position.y, s.position.z]
                                    for s in samples]))
    state = np.array([[s.alpha, s.beta, s.roll, s.pitch, s.heading, s.u, s.roll_rate,
                       s.pitch_rate, s.yaw_rate] for s in samples])
    controls = np.array([[s.elevator, s.aileron, s.rudder, s.throttle] for s in samples])
    return Reference(time=time, position=position, state=state, controls=controls)


def tracking_error_msg(tracking: TrackingError, plan_id: int, stamp_ns: int,
                       frame_id: str) -> TrackingErrorMsg:
    """TrackingError message; the position error in ENU, the cross-track error as a distance."""
    error = ned_to_enu(tracking.position_error)
    msg = TrackingErrorMsg(
        plan_id=int(plan_id), reference_time=float(tracking.reference_time),
        position_error=Vector3(x=float(error[0]), y=float(error[1]), z=float(error[2])),
        position_error_norm=float(tracking.position_error_norm),
        cross_track_error=abs(float(tracking.cross_track_error)), blend=float(tracking.blend),
        state_error=[float(v) for v in tracking.state_error])
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = frame_id
    return msg
