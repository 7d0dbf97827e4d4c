"""The FDM node's flight session (mi_fdm.session) without a graph: clamping, the lockstep step
and ack checks, the realtime stamp check, the watchdog, the failsafe phases, the counters, and a
checkpoint that continues the flight bit for bit."""

import numpy as np
import pytest

from mi_fdm.air import Air, AirSettings
from mi_fdm.checkpoint import COUNTERS, checkpoint_text, load_checkpoint, save_checkpoint
from mi_fdm.errors import FdmError, GroundContactError
from mi_fdm.failsafe import FailsafePhase
from mi_fdm.session import (
    MATCH_SETTLE,
    REOFFER_PERIOD,
    Drop,
    FlightSession,
    SessionSettings,
    Watch,
)
from mi_fdm.simulator import Simulator

IDENTITY = {'fdm_hash': 'test', 'rate_hz': 100.0}
LIMIT = 0.4363  # [rad] DRIFT's elevator, aileron and rudder limit


class FakeClock:
    """Wall clock [s] the test moves by hand."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def lockstep(acks: tuple[str, ...] = ('sensor',), clock=None, **settings) -> FlightSession:
    clock = clock or FakeClock()
    session = FlightSession(SessionSettings(pacing='lockstep', lockstep_acks=acks, **settings),
                            wall_clock=clock)
    session.state_published(lambda: True)  # state 0 went out to every subscriber, matched
    clock.t += MATCH_SETTLE
    session.state_published(lambda: True)  # and re-offered once they had all been for long
    return session


def command(session: FlightSession, i: int) -> np.ndarray:
    """A wiggle on the start trim (elevator and aileron), i the step."""
    c = session.trim.controls.copy()
    c[0] += 0.03 * np.sin(0.05 * i)
    c[1] += 0.05 * np.sin(0.031 * i)
    return c


def test_the_session_starts_in_level_trim_at_the_initial_pose():
    s = FlightSession(SessionSettings(initial_altitude=80.0, initial_north=5.0,
                                      initial_east=-3.0, initial_heading=0.5))
    o = s.sim.observe()
    assert s.step_index == 0 and s.stamp_ns == 0 and s.dt_ns == 10_000_000
    np.testing.assert_allclose(s.sim.state[0:3], [5.0, -3.0, -80.0])
    assert o.psi == pytest.approx(0.5) and o.phi == pytest.approx(0.0, abs=1e-12)
    assert o.airspeed == pytest.approx(22.0)
    assert np.array_equal(s.command, s.trim.controls)
    assert s.phase is FailsafePhase.COMMANDED and s.counters() == dict.fromkeys(COUNTERS, 0)


def test_the_step_is_a_whole_number_of_nanoseconds_and_the_simulator_is_built_at_it():
    seen = []

    def make(dt: float) -> Simulator:
        seen.append(dt)
        return Simulator(dt=dt)

    s = FlightSession(SessionSettings(rate_hz=60.0), make_simulator=make)
    assert s.dt_ns == 16_666_667 and seen == [16_666_667e-9] and s.sim.dt == seen[0]
    s.step()
    assert s.stamp_ns == 16_666_667


def test_a_simulator_in_wind_comes_in_through_the_factory():
    def windy(dt: float) -> Simulator:
        air = Air(AirSettings(wind_ned=(0.0, 4.0, 0.0)), dt, np.random.default_rng(1))
        return Simulator(dt=dt, air=air)

    calm, wind = FlightSession(), FlightSession(make_simulator=windy)
    for _ in range(100):
        calm.step()
        wind.step()
    assert wind.sim.air is not None and calm.sim.air is None
    assert wind.sim.state[1] - calm.sim.state[1] > 0.3  # the side wind pushes it east


def test_bad_settings_are_refused_naming_the_parameter():
    for bad, name in ((dict(rate_hz=0.0), 'rate_hz'), (dict(pacing='fast'), 'pacing'),
                      (dict(lockstep_timeout=0.0), 'lockstep_timeout'),
                      (dict(max_steps=-1), 'max_steps')):
        with pytest.raises(FdmError, match=name):
            SessionSettings(**bad)
    with pytest.raises(FdmError, match='command_timeout'):
        FlightSession(SessionSettings(command_timeout=-1.0))


def test_an_out_of_range_command_is_clamped_counted_and_flown_at_the_limits():
    s = FlightSession()
    wild = np.array([1.0, -2.0, 0.1, 1.5])
    out = s.receive(wild, 0, 0)
    assert out.drop is None and np.array_equal(out.clamped, wild)
    assert np.array_equal(s.command, [LIMIT, -LIMIT, 0.1, 1.0])
    assert s.commands_clamped == 1 and s.commands_received == 1
    assert s.receive(np.array([0.0, 0.0, 0.0, -0.5]), 0, 1).clamped is not None
    assert s.command[3] == 0.0 and s.commands_clamped == 2
    assert s.receive(np.array([0.1, 0.0, 0.0, 0.5]), 0, 2).clamped is None
    assert s.commands_clamped == 2 and s.commands_received == 3


def test_realtime_a_command_stamped_before_the_last_one_is_dropped():
    s = FlightSession()
    first = np.array([0.01, 0.0, 0.0, 0.6])
    assert s.receive(first, 0, 2_000_000).drop is None
    out = s.receive(np.array([0.2, 0.0, 0.0, 0.6]), 0, 1_999_999)
    assert out.drop == Drop('header.stamp', 'stamp 1999999 ns before the last command\'s '
                                            '2000000 ns')
    assert np.array_equal(s.command, first) and s.last_command_ns == 2_000_000
    assert s.receive(first, 0, 2_000_000).drop is None  # the same stamp again is fine
    assert s.commands_received == 3 and s.commands_rejected == 0
    assert not s.receive(first, 0, 3_000_000).answered  # realtime: the node's timer steps


def test_lockstep_a_command_for_another_step_is_dropped_without_a_warning():
    s = lockstep(acks=())
    c = command(s, 0)
    out = s.receive(c, 1, 0)
    assert out.drop == Drop('step', 'answers step 1, the state is step 0', warn=False)
    assert not out.answered and not s.any_command and s.commanded_step == -1
    assert s.receive(c, 0, 0).answered  # no acks awaited: the command is all it takes
    assert s.any_command and s.commanded_step == 0 and np.array_equal(s.command, c)
    s.step()
    assert s.receive(c, 0, 0).drop.field == 'step'  # a late answer to state 0
    assert s.commands_received == 3


def test_lockstep_a_step_is_due_with_its_command_and_every_ack():
    s = lockstep(acks=('planner', 'sensor'))
    assert s.receive_ack('stranger', 0).drop == Drop('node', "'stranger' is not awaited")
    assert s.receive_ack('sensor', 1).drop == Drop('step', 'step 1 is not published yet '
                                                           '(state is step 0)')
    assert not s.receive_ack('sensor', 0).answered
    assert not s.receive(command(s, 0), 0, 0).answered
    assert s.receive_ack('planner', 0).answered and s.acks == {}
    s.step()
    assert s.receive_ack('sensor', 0).drop is None  # old ack: ignored, not counted
    assert not s.receive_ack('sensor', 0).answered and 0 not in s.acks
    assert not s.receive(command(s, 1), 1, 0).answered
    assert not s.receive_ack('sensor', 1).answered
    assert s.receive_ack('planner', 1).answered


def test_lockstep_awaits_the_acks_on_every_ack_period_th_step_only():
    s = lockstep(acks=('sensor',), ack_period=10)
    assert not s.receive(command(s, 0), 0, 0).answered  # step 0: a decision state
    assert s.receive_ack('sensor', 0).answered
    for k in range(1, 10):  # between decision states the command is all it takes
        s.step()
        assert s.receive(command(s, k), k, 0).answered
    s.step()
    assert not s.receive(command(s, 10), 10, 0).answered
    assert s.receive_ack('sensor', 10).answered
    with pytest.raises(FdmError, match='ack_period must be >= 1'):
        SessionSettings(ack_period=0)


def test_a_node_whose_ack_timed_out_is_awaited_on_every_step_until_it_answers_again():
    clock = FakeClock()
    s = lockstep(acks=('planner',), clock=clock, ack_period=10, lockstep_timeout=0.5)
    s.state_published(lambda: True)
    s.receive(command(s, 0), 0, 0)
    clock.t += 1.0
    watch = s.watchdog()  # the planner is away (restarting): no ack of step 0
    assert watch.action is Watch.STEP and watch.missing == ('planner',)
    s.step()
    assert not s.receive(command(s, 1), 1, 0).answered  # step 1 waits for it too now
    assert s.receive_ack('planner', 0).answered  # its late ack of step 0: it is back
    s.step()
    assert s.receive(command(s, 2), 2, 0).answered and s.absent == set()


def test_lockstep_the_first_state_must_reach_every_subscriber_before_the_flight_moves():
    clock = FakeClock()
    s = FlightSession(SessionSettings(pacing='lockstep'), wall_clock=clock)
    s.state_published(lambda: False)  # published, the bag recorder not there yet
    assert not s.receive(command(s, 0), 0, 0).answered
    clock.t += REOFFER_PERIOD
    s.state_published(lambda: True)  # re-offered with everyone in: their side of the match
    assert not s.receive(command(s, 0), 0, 0).answered  # may still be incomplete
    clock.t += MATCH_SETTLE - REOFFER_PERIOD
    s.state_published(lambda: False)  # one dropped out (a subscriber restarting): again
    clock.t += REOFFER_PERIOD
    s.state_published(lambda: True)
    clock.t += MATCH_SETTLE - REOFFER_PERIOD
    s.state_published(lambda: True)  # not yet MATCH_SETTLE since they were all in again
    assert not s.receive(command(s, 0), 0, 0).answered
    clock.t += REOFFER_PERIOD
    s.state_published(lambda: True)  # all matched for MATCH_SETTLE
    assert s.receive(command(s, 0), 0, 0).answered
    s.step()
    asked = []
    s.state_published(lambda: asked.append(1) or False)  # only asked for the first state
    assert asked == [] and s.receive(command(s, 1), 1, 0).answered


def test_the_watchdog_reoffers_the_first_state_then_steps_on_timeouts():
    clock = FakeClock()
    s = lockstep(acks=('sensor',), clock=clock, lockstep_timeout=0.5)
    assert s.watchdog().action is Watch.WAIT
    clock.t += 1.5 * REOFFER_PERIOD  # no command yet: re-offered long before lockstep_timeout
    assert s.watchdog().action is Watch.REOFFER
    s.state_published(lambda: True)
    assert s.watchdog().action is Watch.WAIT
    clock.t += 1.5 * REOFFER_PERIOD
    assert s.watchdog().action is Watch.REOFFER
    s.state_published(lambda: True)
    s.receive(command(s, 0), 0, 0)  # the controller answered, the sensor not yet
    assert s.watchdog().action is Watch.WAIT
    clock.t += 1.5 * REOFFER_PERIOD
    assert s.watchdog().action is Watch.REOFFER  # re-offered: the sensor may have missed it
    s.state_published(lambda: True)
    clock.t += 0.5  # lockstep_timeout after it first reached every subscriber
    watch = s.watchdog()
    assert (watch.action, watch.step, watch.missing) == (Watch.STEP, 0, ('sensor',))
    assert s.lockstep_timeouts == 1
    s.step()
    s.state_published(lambda: True)
    assert s.watchdog().action is Watch.WAIT
    clock.t += 0.6
    s.receive_ack('sensor', 1)
    watch = s.watchdog()
    assert (watch.step, watch.missing) == (1, ('controls',)) and s.lockstep_timeouts == 2
    assert s.acks == {}
    s.stop()
    clock.t += 10.0
    assert s.watchdog().action is Watch.WAIT and not s.step()


def test_the_failsafe_holds_then_flies_the_safe_trim_and_a_command_ends_it():
    s = FlightSession(SessionSettings(command_timeout=0.5, failsafe_hold=1.0))
    s.step()  # no command yet: the failsafe is not armed
    c = command(s, 7)
    s.receive(c, 0, 1)
    changes = []
    for _ in range(200):
        s.step(changes.append)
    assert [(ch.step, ch.phase) for ch in changes] == [
        (52, FailsafePhase.HOLD), (152, FailsafePhase.SAFE_TRIM)]  # silence > 0.5 s, > 1.5 s
    assert changes[0].silence == pytest.approx(0.51)  # the command came at step 1
    assert s.phase is FailsafePhase.SAFE_TRIM and not np.array_equal(s.applied_command(), c)
    o = s.sim.observe()
    elevator = s.trim.controls[0] + 0.5 * (o.theta - s.trim.theta) + 0.05 * o.q
    assert s.applied_command()[0] == pytest.approx(elevator)
    s.receive(c, 0, 2)
    s.step(changes.append)
    assert (changes[-1].step, changes[-1].phase) == (201, FailsafePhase.COMMANDED)
    assert np.array_equal(s.applied_command(), s.command)


def test_ground_contact_stops_the_session():
    s = FlightSession()
    state = s.sim.state
    state[2], state[5] = -0.05, 10.0  # 5 cm up, sinking at 10 m/s
    s.sim.restore(state, s.sim.controls, 0)
    with pytest.raises(GroundContactError):
        s.step()
    assert not s.running and not s.step()


def test_the_session_stops_at_max_steps():
    s = FlightSession(SessionSettings(max_steps=3))
    assert [s.step() for _ in range(4)] == [True, True, True, False]
    assert s.step_index == 3 and s.reached_max_steps and not s.running


def fly(s: FlightSession, clock: FakeClock, steps: range, rng: np.random.Generator) -> None:
    """Lockstep inputs of every kind: commands (some clamped, some for the wrong step, some
    invalid), acks, a silence that ends in the safe trim with a watchdog timeout every step."""
    for i in steps:
        k = s.step_index
        if 60 <= i < 250:
            clock.t += 1.0
            assert s.watchdog().action is Watch.STEP
        else:
            c = command(s, i) + rng.normal(0.0, 1e-3, 4)
            if i % 17 == 3:
                c[1] = 2.0
            if i % 13 == 5:
                s.receive(c, k + 1, 0)
            if i % 11 == 4:
                s.receive_invalid()
            s.receive(c, k, 0)
            assert s.receive_ack('sensor', k).answered
        s.step()
        s.state_published(lambda: True)


def test_a_restored_session_continues_bit_for_bit(tmp_path):
    clock = FakeClock()
    straight = lockstep(clock=clock)
    fly(straight, clock, range(400), np.random.default_rng(3))

    rng = np.random.default_rng(3)
    first = lockstep(clock=clock)
    fly(first, clock, range(230), rng)  # stops in the safe trim
    assert first.phase is FailsafePhase.SAFE_TRIM
    path = tmp_path / 'fdm.checkpoint'
    save_checkpoint(path, first.checkpoint(IDENTITY))
    second = FlightSession(SessionSettings(pacing='lockstep', lockstep_acks=('sensor',)),
                           wall_clock=clock)
    second.restore(load_checkpoint(path, IDENTITY))
    assert second.first_step == first.step_index == 230
    assert checkpoint_text(second.checkpoint(IDENTITY)) == checkpoint_text(
        first.checkpoint(IDENTITY))
    second.state_published(lambda: True)  # the resumed state goes out again (re-offered
    clock.t += MATCH_SETTLE  # once every subscriber has been matched for MATCH_SETTLE)
    second.state_published(lambda: True)
    fly(second, clock, range(230, 400), rng)
    assert second.step_index == straight.step_index == 400
    assert np.array_equal(second.sim.state, straight.sim.state)  # every bit
    assert np.array_equal(second.sim.controls, straight.sim.controls)
    assert second.phase is straight.phase is FailsafePhase.COMMANDED
    assert second.counters() == straight.counters()
    assert np.array_equal(second.command, straight.command)


def test_the_counters_count_every_kind_of_input():
    clock = FakeClock()
    s = lockstep(clock=clock)
    fly(s, clock, range(300), np.random.default_rng(5))
    talking = [i for i in range(300) if not 60 <= i < 250]
    wrong_step = [i for i in talking if i % 13 == 5]    # sent twice, once for the next step
    invalid = [i for i in talking if i % 11 == 4]
    clamped = [i for i in talking if i % 17 == 3]
    assert s.counters() == {
        'commands_received': len(talking) + len(wrong_step) + len(invalid),
        'commands_rejected': len(invalid),
        'commands_clamped': len(clamped) + len(set(clamped) & set(wrong_step)),
        'lockstep_timeouts': 190}
    assert tuple(s.counters()) == COUNTERS
