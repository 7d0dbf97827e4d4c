"""A kinematic primitive library for the connection tests and benchmark (test support only).

Not flown on the FDM: each maneuver blends the eq. 1 state of one trim into another's with a
smoothstep plus a random excursion (a roll, pitch or speed bump), then integrates heading from
the Euler rates and position from airspeed along the heading and flight-path angle. That is all
the connection search and the splice need: a state trajectory with a consistent position and
heading.
"""

import math

import numpy as np

from mi_planner.library import KIND_MANEUVER, Library, Maneuver, Trim

GRAVITY = 9.80665

# (name, airspeed [m/s], flight-path angle [deg], bank [deg]): 11 trims as in the paper.
TRIMS = (
    ('level_16', 16.0, 0.0, 0.0), ('level_19', 19.0, 0.0, 0.0), ('level_22', 22.0, 0.0, 0.0),
    ('level_25', 25.0, 0.0, 0.0), ('level_28', 28.0, 0.0, 0.0),
    ('left_20', 22.0, 0.0, -20.0), ('right_20', 22.0, 0.0, 20.0),
    ('left_45', 22.0, 0.0, -45.0), ('right_45', 22.0, 0.0, 45.0),
    ('climb_5', 20.0, 5.0, 0.0), ('descend_5', 24.0, -5.0, 0.0),
)

# Settling times [s] for [alpha beta phi theta psi u p q r] that stand in for the controller's
# closed-loop measurement where it is not available (a test stand-in, not a measurement).
STAND_IN_SETTLING = (1.5, 2.0, 3.0, 3.0, 6.0, 8.0, 1.5, 1.5, 2.0)


def stand_in_settle(index: int, x0: float) -> float:
    """Settling function of the stand-in (ignores x0)."""
    return STAND_IN_SETTLING[index]


def _trim_x9(speed: float, gamma: float, phi: float) -> np.ndarray:
    alpha = 0.02 + 60.0 / speed ** 2 / max(math.cos(phi), 0.3)
    theta = alpha + gamma
    psidot = GRAVITY * math.tan(phi) / speed
    p = -psidot * math.sin(theta)
    q = psidot * math.sin(phi) * math.cos(theta)
    r = psidot * math.cos(phi) * math.cos(theta)
    return np.array([alpha, 0.0, phi, theta, 0.0, speed * math.cos(alpha), p, q, r])


def make_trims(count: int = len(TRIMS)) -> tuple[Trim, ...]:
    """The first `count` trims of TRIMS."""
    trims = []
    for k, (name, speed, gamma_deg, bank_deg) in enumerate(TRIMS[:count]):
        gamma, phi = math.radians(gamma_deg), math.radians(bank_deg)
        x9 = _trim_x9(speed, gamma, phi)
        turn = GRAVITY * math.tan(phi) / speed
        state = np.zeros(13)
        state[3], state[5] = x9[5], x9[5] * math.tan(x9[0])
        state[6] = 1.0
        trims.append(Trim(id=k, name=name, airspeed=speed, flight_path_angle=gamma,
                          turn_rate=turn, state=state, controls=np.zeros(4), x9=x9,
                          velocity=np.array([speed * math.cos(gamma), 0.0,
                                             -speed * math.sin(gamma), turn])))
    return tuple(trims)


def make_maneuver(k: int, start: Trim, end: Trim, duration: float, sample_period: float,
                  rng: np.random.Generator) -> Maneuver:
    """A kinematic maneuver from trim `start` to trim `end` with a random excursion."""
    time = np.arange(0.0, duration + 1e-9, sample_period)
    tau = time / time[-1]
    s = np.clip((tau - 0.05) / 0.9, 0.0, 1.0)
    blend = s * s * (3 - 2 * s)
    # Excursions: 1 to 3 half-waves, independent per state, zero at both ends.
    waves = rng.integers(1, 4, size=9)
    bump = np.sin(np.pi * tau[:, None] * waves) * np.sin(np.pi * tau[:, None])
    excursion = rng.normal(0.0, [0.05, 0.02, 0.8, 0.3, 0.0, 3.0, 0.8, 0.5, 0.3])
    state = start.x9 + blend[:, None] * (end.x9 - start.x9) + bump * excursion
    alpha, phi, theta, u = state[:, 0], state[:, 2], state[:, 3], state[:, 5]
    q, r = state[:, 7], state[:, 8]
    psidot = (q * np.sin(phi) + r * np.cos(phi)) / np.cos(theta)
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (psidot[1:] + psidot[:-1])
                                                * sample_period)])
    state[:, 4] = heading
    speed = u / np.cos(alpha)
    gamma = theta - alpha
    velocity = np.column_stack([speed * np.cos(gamma) * np.cos(heading),
                                speed * np.cos(gamma) * np.sin(heading),
                                -speed * np.sin(gamma)])
    position = np.concatenate([np.zeros((1, 3)), np.cumsum(
        0.5 * (velocity[1:] + velocity[:-1]) * sample_period, axis=0)])
    return Maneuver(id=k, name=f'{start.name}_to_{end.name}_{k}', kind=KIND_MANEUVER,
                    start_trim=start.id, end_trim=end.id, time=time, position=position,
                    heading=heading, state=state, controls=np.zeros((len(time), 4)))


def make_library(trims: int = 4, maneuvers: int = 12, sample_period: float = 0.1,
                 duration: tuple[float, float] = (2.0, 4.0), seed: int = 0) -> Library:
    """A kinematic library: every ordered trim pair once, then random pairs, up to `maneuvers`.

    Durations uniform in `duration` [s], samples every `sample_period` [s].
    """
    rng = np.random.default_rng(seed)
    trim_set = make_trims(trims)
    pairs = [(a, b) for a in range(trims) for b in range(trims)]
    while len(pairs) < maneuvers:
        pairs.append(tuple(rng.integers(0, trims, 2)))
    built = tuple(make_maneuver(k, trim_set[a], trim_set[b], rng.uniform(*duration),
                                sample_period, rng)
                  for k, (a, b) in enumerate(pairs[:maneuvers]))
    return Library(trims=trim_set, maneuvers=built, sample_period=sample_period,
                   fdm_hash='kinematic-test-library', generator_version='connections_fixtures')
