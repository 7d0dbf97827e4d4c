"""FlightGear native-FDM output: the Drift's state as FlightGear's `FGNetFDM` UDP packet.

As in the paper (Sec. IV, Fig. 5), FlightGear renders the flight: started with
`fgfs --fdm=null --native-fdm=socket,in,30,,5550,udp`, it draws the aircraft wherever the
packets put it. The layout is FlightGear's `FGNetFDM`, version 24, from
`src/Network/net_fdm.hxx` of the FlightGear sources (the packer is `FGProps2FDM` in
`src/Network/native_fdm.cxx`): 408 bytes, every field in network byte order (big endian),
doubles 8 bytes, floats and (u)int32 4 bytes, no padding beyond the explicit `padding` word.

| offset | field | type | here |
| --- | --- | --- | --- |
| 0 | version | uint32 | 24 |
| 4 | padding | uint32 | 0 |
| 8, 16, 24 | longitude, latitude, altitude | double | geodetic WGS-84 [rad, rad, m] |
| 32 | agl | float | [m] above the flat ground (-pd) |
| 36, 40, 44 | phi, theta, psi | float | 3-2-1 Euler angles [rad], psi from north |
| 48, 52 | alpha, beta | float | [rad] still air |
| 56, 60, 64 | phidot, thetadot, psidot | float | Euler angle rates [rad/s] |
| 68 | vcas | float | [kt] calibrated airspeed (= equivalent, Mach < 0.1) |
| 72 | climb_rate | float | [ft/s] |
| 76, 80, 84 | v_north, v_east, v_down | float | [ft/s] NED inertial velocity |
| 88, 92, 96 | v_body_u, v_body_v, v_body_w | float | [ft/s] FRD body velocity |
| 100, 104, 108 | A_X_pilot, A_Y_pilot, A_Z_pilot | float | [ft/s^2] 0 (not computed) |
| 112, 116 | stall_warning, slip_deg | float | 0 |
| 120 | num_engines | uint32 | 1 |
| 124 | eng_state[4] | uint32 | 2 (running) while throttle > 0, else 0 |
| 140 ... 268 | rpm, fuel_flow, fuel_px, egt, cht, mp_osi, tit, oil_temp, oil_px [4] | float | 0 |
| 284 | num_tanks | uint32 | 0 (electric) |
| 288 | fuel_quantity[4] | float | 0 |
| 304 | num_wheels | uint32 | 0 (hand launched) |
| 308 | wow[3] | uint32 | 0 |
| 320, 332, 344 | gear_pos, gear_steer, gear_compression [3] | float | 0 |
| 356 | cur_time | uint32 | 0 (FlightGear's reader ignores it) |
| 360 | warp | int32 | 0 |
| 364 | visibility | float | 0 (ignored by the reader) |
| 368, 372 | elevator, elevator_trim_tab | float | normalised -1..1; tab 0 |
| 376, 380 | left_flap, right_flap | float | 0 |
| 384, 388, 392 | left_aileron, right_aileron, rudder | float | normalised -1..1 |
| 396 ... 404 | nose_wheel, speedbrake, spoilers | float | 0 |

Surfaces, from the ControlSurfaces.msg conventions divided by the actuator limits: elevator
+delta_e (trailing edge down), left_aileron +delta_a and right_aileron -delta_a (positive = left
trailing edge down, right up: a right roll), rudder -delta_r (FlightGear's positive rudder is
trailing edge right, nose right; ours is trailing edge left).
The NED origin of the core frame sits at a geodetic origin (default: FlightGear's default
airport KSFO, whose scenery ships with every FlightGear); headings are kept relative to north at
that origin (over a 1 km field, local north turns by about 1e-4 rad).
"""

from __future__ import annotations

import ipaddress
import math
import socket
import struct
from dataclasses import dataclass

import numpy as np

from mi_fdm.atmosphere import density
from mi_fdm.errors import FdmError
from mi_fdm.params import DRIFT, DriftParams
from mi_fdm.simulator import observe_state

FG_NET_FDM_VERSION = 24
WGS84_A = 6378137.0                    # [m] semi-major axis
WGS84_F = 1.0 / 298.257223563          # flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)   # first eccentricity squared
FEET = 0.3048                          # [m] per foot
KNOT = 1852.0 / 3600.0                 # [m/s] per knot
SEA_LEVEL_DENSITY = 1.225              # [kg/m^3] ISA

# (name, struct code, count) in the order of net_fdm.hxx version 24.
_ENGINE_ARRAYS = ('rpm', 'fuel_flow', 'fuel_px', 'egt', 'cht', 'mp_osi', 'tit', 'oil_temp',
                  'oil_px')
_SURFACES = ('elevator', 'elevator_trim_tab', 'left_flap', 'right_flap', 'left_aileron',
             'right_aileron', 'rudder', 'nose_wheel', 'speedbrake', 'spoilers')
LAYOUT: tuple[tuple[str, str, int], ...] = (
    ('version', 'I', 1), ('padding', 'I', 1),
    ('longitude', 'd', 1), ('latitude', 'd', 1), ('altitude', 'd', 1),
    *((n, 'f', 1) for n in ('agl', 'phi', 'theta', 'psi', 'alpha', 'beta', 'phidot',
                            'thetadot', 'psidot', 'vcas', 'climb_rate', 'v_north', 'v_east',
                            'v_down', 'v_body_u', 'v_body_v', 'v_body_w', 'A_X_pilot',
                            'A_Y_pilot', 'A_Z_pilot', 'stall_warning', 'slip_deg')),
    ('num_engines', 'I', 1), ('eng_state', 'I', 4),
    *((n, 'f', 4) for n in _ENGINE_ARRAYS),
    ('num_tanks', 'I', 1), ('fuel_quantity', 'f', 4),
    ('num_wheels', 'I', 1), ('wow', 'I', 3),
    ('gear_pos', 'f', 3), ('gear_steer', 'f', 3), ('gear_compression', 'f', 3),
    ('cur_time', 'I', 1), ('warp', 'i', 1), ('visibility', 'f', 1),
    *((n, 'f', 1) for n in _SURFACES),
)
PACKET_FORMAT = '!' + ''.join(f'{count}{code}' for _, code, count in LAYOUT)
PACKET_SIZE = struct.calcsize(PACKET_FORMAT)  # 408 bytes


class FlightGearError(FdmError):
    """Bad FlightGear output settings, a refused host, or a failed send."""


@dataclass(frozen=True)
class FlightGearSettings:
    """Where and how often to send, and where the NED origin is on the Earth (SI, radians)."""

    host: str = '127.0.0.1'
    port: int = 5550                                   # [UDP port] FlightGear's native-fdm input
    rate_hz: float = 30.0                              # [Hz] of the times passed to `update`
    origin_latitude: float = math.radians(37.618806)   # [rad] geodetic, KSFO reference point
    origin_longitude: float = math.radians(-122.375417)  # [rad] positive east
    origin_altitude: float = 4.0                       # [m] of the ground at the NED origin
    allow_remote: bool = False                         # send to a non-loopback host

    def __post_init__(self) -> None:
        if not 0 < self.port < 65536:
            raise FlightGearError(f'flightgear port must be 1..65535, got {self.port}')
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise FlightGearError(f'flightgear rate must be positive [Hz], got {self.rate_hz}')
        if not abs(self.origin_latitude) < math.pi / 2:
            raise FlightGearError(f'origin latitude must be inside (-pi/2, pi/2) rad, got '
                                  f'{self.origin_latitude}')


def geodetic_to_ecef(latitude: float, longitude: float, altitude: float) -> np.ndarray:
    """WGS-84 geodetic [rad, rad, m above the ellipsoid] -> ECEF [m]."""
    sin_lat = math.sin(latitude)
    n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
    return np.array([(n + altitude) * math.cos(latitude) * math.cos(longitude),
                     (n + altitude) * math.cos(latitude) * math.sin(longitude),
                     (n * (1.0 - WGS84_E2) + altitude) * sin_lat])


def ecef_to_geodetic(ecef: np.ndarray) -> tuple[float, float, float]:
    """ECEF [m] -> WGS-84 (latitude [rad], longitude [rad], altitude [m]); fixed-point
    iteration on the latitude, converged to well below a millimetre near the surface."""
    x, y, z = (float(c) for c in ecef)
    p = math.hypot(x, y)
    latitude = math.atan2(z, p * (1.0 - WGS84_E2))
    for _ in range(8):
        sin_lat = math.sin(latitude)
        n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
        latitude = math.atan2(z + WGS84_E2 * n * sin_lat, p)
    sin_lat = math.sin(latitude)
    altitude = (p * math.cos(latitude) + z * sin_lat
                - WGS84_A * math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat))
    return latitude, math.atan2(y, x), altitude


def ned_to_geodetic(ned: np.ndarray, settings: FlightGearSettings) -> tuple[float, float, float]:
    """A core-frame NED position [m] -> geodetic (latitude, longitude [rad], altitude [m])."""
    lat0, lon0 = settings.origin_latitude, settings.origin_longitude
    sl, cl, so, co = math.sin(lat0), math.cos(lat0), math.sin(lon0), math.cos(lon0)
    ned_to_ecef = np.array([[-sl * co, -so, -cl * co],
                            [-sl * so, co, -cl * so],
                            [cl, 0.0, -sl]])
    origin = geodetic_to_ecef(lat0, lon0, settings.origin_altitude)
    return ecef_to_geodetic(origin + ned_to_ecef @ np.asarray(ned, dtype=float))


def euler_rates(phi: float, theta: float, p: float, q: float, r: float
                ) -> tuple[float, float, float]:
    """FRD body rates [rad/s] -> 3-2-1 Euler angle rates (phidot, thetadot, psidot) [rad/s]."""
    s, c = math.sin(phi), math.cos(phi)
    lateral = q * s + r * c
    return p + math.tan(theta) * lateral, q * c - r * s, lateral / math.cos(theta)


def fdm_packet(state: np.ndarray, controls: np.ndarray,
               settings: FlightGearSettings = FlightGearSettings(),
               params: DriftParams = DRIFT, air: np.ndarray | None = None) -> bytes:
    """The FGNetFDM v24 packet of a 13-state and a control vector [de, da, dr, throttle];
    `air`: the air row (9,) of mi_fdm.air the state flies in (Simulator.air_row()), so alpha,
    beta and the airspeed are relative to the air (None: still air)."""
    x = np.asarray(state, dtype=float)
    de, da, dr, throttle = (float(c) for c in controls)
    obs = observe_state(x, air=air)
    latitude, longitude, altitude = ned_to_geodetic(x[0:3], settings)
    height = -float(x[2])
    phidot, thetadot, psidot = euler_rates(obs.phi, obs.theta, obs.p, obs.q, obs.r)
    v_n, v_e, v_d = (float(v) / FEET for v in obs.velocity_ned)
    eas = obs.airspeed * math.sqrt(density(height) / SEA_LEVEL_DENSITY)

    def norm(value: float, limit: float) -> float:
        return min(max(value / limit, -1.0), 1.0)

    values = {
        'version': FG_NET_FDM_VERSION,
        'longitude': longitude, 'latitude': latitude, 'altitude': altitude,
        'agl': height, 'phi': obs.phi, 'theta': obs.theta, 'psi': obs.psi,
        'alpha': obs.alpha, 'beta': obs.beta,
        'phidot': phidot, 'thetadot': thetadot, 'psidot': psidot,
        'vcas': eas / KNOT, 'climb_rate': -v_d,
        'v_north': v_n, 'v_east': v_e, 'v_down': v_d,
        'v_body_u': x[3] / FEET, 'v_body_v': x[4] / FEET, 'v_body_w': x[5] / FEET,
        'num_engines': 1, 'eng_state': [2 if throttle > 0 else 0, 0, 0, 0],
        'elevator': norm(de, params.elevator_limit),
        'left_aileron': norm(da, params.aileron_limit),
        'right_aileron': -norm(da, params.aileron_limit),
        'rudder': -norm(dr, params.rudder_limit),
    }
    flat: list[float | int] = []
    for name, code, count in LAYOUT:
        value = values.get(name, 0)
        items = list(value) if isinstance(value, list) else [value] * count
        flat += [int(v) for v in items] if code in 'Ii' else [float(v) for v in items]
    return struct.pack(PACKET_FORMAT, *flat)


def is_loopback(host: str) -> bool:
    """True if every address `host` resolves to is a loopback address."""
    try:
        infos = socket.getaddrinfo(host, None, socket.AF_INET, socket.SOCK_DGRAM)
    except socket.gaierror as error:
        raise FlightGearError(f'flightgear host {host!r} does not resolve: {error}') from None
    return all(ipaddress.ip_address(info[4][0]).is_loopback for info in infos)


class FlightGearSender:
    """UDP sender of FGNetFDM packets at `rate_hz` of the caller's (simulation) time.

    Refuses a non-loopback host unless `settings.allow_remote` (the packets are unauthenticated
    and describe the aircraft's position).
    """

    def __init__(self, settings: FlightGearSettings = FlightGearSettings(),
                 params: DriftParams = DRIFT) -> None:
        self.settings, self.params = settings, params
        self.loopback = is_loopback(settings.host)
        if not (self.loopback or settings.allow_remote):
            raise FlightGearError(f'flightgear host {settings.host} is not a loopback address; '
                                  f'set it explicitly (allow_remote) to send there')
        self.address = (settings.host, settings.port)
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.period = 1.0 / settings.rate_hz
        self.next_time = -math.inf
        self.sent = 0

    def send(self, packet: bytes) -> None:
        try:
            self.socket.sendto(packet, self.address)
        except OSError as error:
            raise FlightGearError(f'flightgear send to {self.address[0]}:{self.address[1]} '
                                  f'failed: {error.strerror or error}') from None
        self.sent += 1

    def update(self, time: float, state: np.ndarray, controls: np.ndarray,
               air: np.ndarray | None = None) -> bool:
        """Send the packet of this state if `time` [s] reached the next send time; True if sent.
        `air`: as for `fdm_packet`.

        Times are kept on a grid of 1 / rate_hz (the average rate is exact); after a jump in
        time the grid restarts at the new time.
        """
        if time < self.next_time - 1e-9:
            return False
        self.send(fdm_packet(state, controls, self.settings, self.params, air))
        self.next_time = (self.next_time + self.period
                          if math.isfinite(self.next_time) else time + self.period)
        if self.next_time <= time:
            self.next_time = time + self.period
        return True

    def close(self) -> None:
        self.socket.close()
