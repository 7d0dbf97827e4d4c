"""FlightGear native-FDM output: the FGNetFDM v24 packet decoded with an independent layout.

The offsets below are written out by hand from FlightGear's src/Network/net_fdm.hxx (version 24)
rather than taken from mi_fdm.flightgear, so a shifted or mistyped field shows up here.
"""

import math
import socket
import struct

import numpy as np
import pytest

from mi_common.frames import euler_to_quat
from mi_fdm.flightgear import (
    FlightGearError,
    FlightGearSender,
    FlightGearSettings,
    fdm_packet,
    ned_to_geodetic,
)
from mi_fdm.params import DRIFT

FT = 0.3048
KT = 1852.0 / 3600.0
# Offsets [bytes] of net_fdm.hxx v24 (big endian): doubles 'd', floats 'f', uint32 'I'.
DOUBLES = {'longitude': 8, 'latitude': 16, 'altitude': 24}
FLOATS = {'agl': 32, 'phi': 36, 'theta': 40, 'psi': 44, 'alpha': 48, 'beta': 52,
          'phidot': 56, 'thetadot': 60, 'psidot': 64, 'vcas': 68, 'climb_rate': 72,
          'v_north': 76, 'v_east': 80, 'v_down': 84, 'v_body_u': 88, 'v_body_v': 92,
          'v_body_w': 96, 'A_Z_pilot': 108, 'rpm0': 140, 'elevator': 368,
          'elevator_trim_tab': 372, 'left_flap': 376, 'left_aileron': 384,
          'right_aileron': 388, 'rudder': 392, 'spoilers': 404}
UINTS = {'version': 0, 'padding': 4, 'num_engines': 120, 'eng_state0': 124, 'num_tanks': 284,
         'num_wheels': 304, 'cur_time': 356}
EQUATOR = FlightGearSettings(origin_latitude=0.0, origin_longitude=0.0, origin_altitude=0.0)


def decode(packet: bytes) -> dict[str, float]:
    assert len(packet) == 408
    out = {k: struct.unpack_from('>d', packet, o)[0] for k, o in DOUBLES.items()}
    out |= {k: struct.unpack_from('>f', packet, o)[0] for k, o in FLOATS.items()}
    out |= {k: struct.unpack_from('>I', packet, o)[0] for k, o in UINTS.items()}
    return out


def _state(north=0.0, east=0.0, height=100.0, uvw=(20.0, 1.0, 2.0), euler=(0.2, 0.1, 1.0),
           pqr=(0.3, -0.2, 0.1)) -> np.ndarray:
    x = np.zeros(13)
    x[0:3] = north, east, -height
    x[3:6] = uvw
    x[6:10] = euler_to_quat(*euler)
    x[10:13] = pqr
    return x


def test_packet_fields_against_hand_values():
    state = _state()
    controls = np.array([0.5 * DRIFT.elevator_limit, -0.25 * DRIFT.aileron_limit,
                         0.1 * DRIFT.rudder_limit, 0.6])
    fields = decode(fdm_packet(state, controls, EQUATOR))
    assert fields['version'] == 24 and fields['padding'] == 0
    assert fields['latitude'] == pytest.approx(0.0, abs=1e-12)
    assert fields['longitude'] == pytest.approx(0.0, abs=1e-12)
    assert fields['altitude'] == pytest.approx(100.0, abs=1e-6)
    assert fields['agl'] == pytest.approx(100.0)
    phi, theta, psi = 0.2, 0.1, 1.0
    assert (fields['phi'], fields['theta'], fields['psi']) == pytest.approx((phi, theta, psi),
                                                                            abs=1e-6)
    assert fields['alpha'] == pytest.approx(math.atan2(2.0, 20.0), abs=1e-6)
    assert fields['beta'] == pytest.approx(math.asin(1.0 / math.sqrt(405.0)), abs=1e-6)
    # Euler rates by hand: phidot = p + tan(theta) (q sin phi + r cos phi), ...
    p, q, r = 0.3, -0.2, 0.1
    lateral = q * math.sin(phi) + r * math.cos(phi)
    assert fields['phidot'] == pytest.approx(p + math.tan(theta) * lateral, abs=1e-6)
    assert fields['thetadot'] == pytest.approx(q * math.cos(phi) - r * math.sin(phi), abs=1e-6)
    assert fields['psidot'] == pytest.approx(lateral / math.cos(theta), abs=1e-6)
    assert (fields['v_body_u'], fields['v_body_v'], fields['v_body_w']) == pytest.approx(
        (20.0 / FT, 1.0 / FT, 2.0 / FT), rel=1e-6)
    # NED velocity: rotate the body velocity with the 3-2-1 matrix written out by hand.
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))
    body_to_ned = np.array([
        [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
        [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
        [-st, sf * ct, cf * ct]])
    v_ned = body_to_ned @ np.array([20.0, 1.0, 2.0])
    assert (fields['v_north'], fields['v_east'], fields['v_down']) == pytest.approx(
        tuple(v_ned / FT), rel=1e-5)
    assert fields['climb_rate'] == pytest.approx(-v_ned[2] / FT, rel=1e-5)
    # Calibrated = equivalent airspeed at 100 m ISA: rho = 1.2133 kg/m^3.
    assert fields['vcas'] == pytest.approx(math.sqrt(405.0) * math.sqrt(1.2133 / 1.225) / KT,
                                           rel=2e-4)
    assert fields['elevator'] == pytest.approx(0.5)
    assert fields['left_aileron'] == pytest.approx(-0.25)
    assert fields['right_aileron'] == pytest.approx(0.25)
    assert fields['rudder'] == pytest.approx(-0.1)  # FlightGear: positive = trailing edge right
    assert fields['elevator_trim_tab'] == fields['left_flap'] == fields['spoilers'] == 0.0
    assert fields['num_engines'] == 1 and fields['eng_state0'] == 2
    assert fields['num_tanks'] == fields['num_wheels'] == fields['cur_time'] == 0


def test_surfaces_are_clipped_to_the_normalised_range():
    controls = np.array([2 * DRIFT.elevator_limit, 0.0, -3 * DRIFT.rudder_limit, 0.0])
    fields = decode(fdm_packet(_state(), controls, EQUATOR))
    assert fields['elevator'] == 1.0 and fields['rudder'] == 1.0
    assert fields['eng_state0'] == 0  # motor off


def test_geodetic_position_against_the_radii_of_curvature():
    # 1 km north on the equator: dlat = 1000 / M, M = a (1 - e^2) the meridian radius there;
    # moving along the tangent plane raises the altitude by d^2 / (2 M).
    a, e2 = 6378137.0, 0.00669437999014
    meridian = a * (1 - e2)
    lat, lon, alt = ned_to_geodetic(np.array([1000.0, 0.0, 0.0]), EQUATOR)
    assert lat == pytest.approx(1000.0 / meridian, rel=1e-6) and lon == 0.0
    assert alt == pytest.approx(1000.0 ** 2 / (2 * meridian), abs=1e-4)
    # 1 km east at 45 deg: dlon = 1000 / (N cos lat), N = a / sqrt(1 - e^2 sin^2 lat).
    origin = FlightGearSettings(origin_latitude=math.radians(45.0), origin_longitude=0.3,
                                origin_altitude=10.0)
    normal = a / math.sqrt(1 - e2 * 0.5)
    lat, lon, alt = ned_to_geodetic(np.array([0.0, 1000.0, -50.0]), origin)
    assert lon - 0.3 == pytest.approx(1000.0 / (normal * math.cos(math.radians(45.0))),
                                      rel=1e-5)
    assert lat == pytest.approx(math.radians(45.0), abs=2e-8)  # tangent plane: tiny south shift
    assert alt == pytest.approx(60.0 + 1000.0 ** 2 / (2 * normal), abs=1e-3)
    # The origin itself maps to the origin exactly.
    assert ned_to_geodetic(np.zeros(3), origin) == pytest.approx(
        (math.radians(45.0), 0.3, 10.0), abs=1e-9)


@pytest.fixture
def receiver():
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(('127.0.0.1', 0))
    sock.settimeout(15.0)
    yield sock
    sock.close()


def test_sender_sends_at_the_rate_of_the_given_time(receiver):
    port = receiver.getsockname()[1]
    sender = FlightGearSender(FlightGearSettings(port=port, rate_hz=30.0))
    state, controls = _state(), np.array([0.0, 0.0, 0.0, 0.5])
    sent_at = [k * 0.01 for k in range(101) if sender.update(k * 0.01, state, controls)]
    sender.close()
    # 100 Hz samples over [0, 1] s: a packet at the first sample at or after each j / 30 s.
    expected = [math.ceil(j * 100 / 30 - 1e-9) / 100 for j in range(31)]
    assert sent_at == pytest.approx(expected)
    received = [receiver.recv(1024) for _ in expected]
    assert {len(p) for p in received} == {408}
    assert decode(received[0])['psi'] == pytest.approx(1.0, abs=1e-6)


def test_non_loopback_host_is_refused_unless_allowed():
    with pytest.raises(FlightGearError, match='not a loopback'):
        FlightGearSender(FlightGearSettings(host='192.0.2.1'))
    FlightGearSender(FlightGearSettings(host='192.0.2.1', allow_remote=True)).close()
    with pytest.raises(FlightGearError, match='port'):
        FlightGearSettings(port=0)


@pytest.mark.graph
def test_fdm_node_streams_its_state(graph, receiver):
    port = receiver.getsockname()[1]
    graph.start(graph.module('mi_fdm.fdm_node', '--ros-args', '-p', 'flightgear_enabled:=true',
                             '-p', f'flightgear_port:={port}', '-p', 'initial_altitude:=80.0',
                             '-p', 'initial_heading:=0.5', '-p', 'initial_north:=1000.0'),
                'fdm')
    first = decode(receiver.recv(1024))
    settings = FlightGearSettings()
    lat, lon, _ = ned_to_geodetic(np.array([1000.0, 0.0, -80.0]), settings)
    assert first['version'] == 24
    assert first['agl'] == pytest.approx(80.0)
    assert first['altitude'] == pytest.approx(4.0 + 80.0, abs=0.2)  # KSFO ground + curvature
    assert (first['latitude'], first['longitude']) == pytest.approx((lat, lon), abs=1e-9)
    assert first['psi'] == pytest.approx(0.5, abs=1e-6) and first['phi'] == pytest.approx(0.0)
    assert first['vcas'] == pytest.approx(22.0 / KT, rel=0.02)  # trimmed at 22 m/s TAS
    # The stream goes on while the model flies (about 30 packets per simulated second).
    later = [decode(receiver.recv(1024)) for _ in range(10)]
    assert later[-1]['latitude'] > first['latitude']  # flying north
