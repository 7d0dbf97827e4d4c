"""A kinematic primitive library and brute-force eq. 1 connections, for planner tests only.

Never the product library (that one is flown on the FDM). Everything is a coordinated, level or
gently climbing flight at AIRSPEED = 22 m/s, integrated in closed form per small step and sampled
every SAMPLE_PERIOD = 0.1 s:

- Trims: level turns at bank phi in {-45, -30, -15, 0, 15, 30, 45} deg (ids 0..6, turn rate
  g tan(phi) / V, so 45 deg gives a 49 m radius) and straight climb / descent at +-5 deg (7, 8).
- Maneuvers (kind 'maneuver'): smooth bank transitions between level trims 15 or 30 deg apart
  (cosine roll profile at about 45 deg/s), level <-> climb / descent transitions, and from level
  straight flight: about 50 (roll in and out only), 90 and 180 deg heading changes at 60 deg
  bank (the 180 deg reversal is the long aggressive one, 6 s) and S-turn sidesteps at 45 deg
  bank (5.3 and 7.3 s).
- The eq. 1 state: alpha grows with the load factor n = 1 / cos(phi), beta = 0, theta = alpha +
  gamma, u = V cos(alpha), body rates of a coordinated turn p = phi_dot - psi_dot sin(theta),
  q = psi_dot sin(phi) cos(theta), r = psi_dot cos(phi) cos(theta). Controls are plausible
  feed-forward values (elevator with n, aileron with phi_dot, throttle with n and gamma).
"""

import math

import numpy as np

from mi_common.frames import euler_to_quat
from mi_planner.connections import ConnectionLibrary, ConnectionSettings, from_pairs
from mi_planner.library import KIND_MANEUVER, Library, Maneuver, Trim

AIRSPEED = 22.0         # [m/s]
SAMPLE_PERIOD = 0.1     # [s]
GRAVITY = 9.81          # [m/s^2]
ALPHA_LEVEL = 0.06      # [rad] angle of attack at n = 1
ALPHA_PER_G = 0.04      # [rad] more per unit of extra load factor
ROLL_RATE = math.radians(45.0)  # [rad/s] mean roll rate of the transitions
LEVEL_BANKS = (-45, -30, -15, 0, 15, 30, 45)  # [deg]
CLIMB_ANGLE = math.radians(5.0)  # [rad]
STRAIGHT = LEVEL_BANKS.index(0)
SUBSTEPS = 10           # integration steps per sample

# Eq. 1 weights 1 / x0 (t0 = 1 s for every state): alpha, beta, phi, theta, psi, u, p, q, r.
# psi has weight 0: heading is a symmetry-group variable, the splice aligns it.
X0 = np.array([0.02, 0.02, 0.1, 0.05, np.inf, 1.0, 0.2, 0.1, 0.1])
WEIGHTS = 1.0 / X0
T_AB_MAX = 1.0          # [s] admissible eq. 1 distance of the test connections


def _alpha(phi: np.ndarray) -> np.ndarray:
    return ALPHA_LEVEL + ALPHA_PER_G * (1.0 / np.cos(phi) - 1.0)


def _x9(phi, phi_dot, gamma, psi, psi_dot) -> np.ndarray:
    """Eq. 1 states (N, 9) of coordinated flight (module docstring)."""
    phi, phi_dot, gamma, psi, psi_dot = np.broadcast_arrays(
        *(np.asarray(v, float) for v in (phi, phi_dot, gamma, psi, psi_dot)))
    alpha = _alpha(phi)
    theta = alpha + gamma
    return np.column_stack([
        alpha, np.zeros_like(phi), phi, theta, psi, AIRSPEED * np.cos(alpha),
        phi_dot - psi_dot * np.sin(theta), psi_dot * np.sin(phi) * np.cos(theta),
        psi_dot * np.cos(phi) * np.cos(theta)])


def _controls(phi, phi_dot, gamma) -> np.ndarray:
    phi, phi_dot, gamma = np.broadcast_arrays(*(np.asarray(v, float) for v in (phi, phi_dot,
                                                                                gamma)))
    n = 1.0 / np.cos(phi)
    return np.column_stack([-0.03 - 0.05 * (n - 1.0), 0.02 * phi_dot, np.zeros_like(phi),
                            0.45 + 0.1 * (n - 1.0) + 2.0 * gamma])


def _trim(trim_id: int, name: str, phi: float, gamma: float) -> Trim:
    psi_dot = GRAVITY * math.tan(phi) / AIRSPEED
    x9 = _x9(phi, 0.0, gamma, 0.0, psi_dot)[0]
    alpha, theta = x9[0], x9[3]
    state = np.zeros(13)
    state[3] = AIRSPEED * math.cos(alpha)
    state[5] = AIRSPEED * math.sin(alpha)
    state[6:10] = euler_to_quat(phi, theta, 0.0)
    state[10:13] = x9[6:9]
    return Trim(id=trim_id, name=name, airspeed=AIRSPEED, flight_path_angle=gamma,
                turn_rate=psi_dot, state=state, controls=_controls(phi, 0.0, gamma)[0],
                x9=x9, velocity=np.array([AIRSPEED * math.cos(gamma), 0.0,
                                          -AIRSPEED * math.sin(gamma), psi_dot]))


def _smooth(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cosine step 0 -> 1 on tau in [0, 1] and its derivative d/dtau."""
    tau = np.clip(tau, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * tau), 0.5 * np.pi * np.sin(np.pi * tau)


def _profile(knots: list[tuple[float, float]], t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Value and rate of a piecewise cosine-smoothed profile through (duration, target) knots.

    Starts at knots[0][1]; each following knot moves to its target over its duration.
    """
    value = np.full_like(t, knots[0][1])
    rate = np.zeros_like(t)
    start, level = 0.0, knots[0][1]
    for duration, target in knots[1:]:
        if duration > 0.0:
            s, ds = _smooth((t - start) / duration)
            inside = (t >= start) & (t <= start + duration)
            value = np.where(t >= start, level + (target - level) * s, value)
            rate = np.where(inside, (target - level) * ds / duration, rate)
        start, level = start + duration, target
    return value, rate


def _fly(maneuver_id: int, name: str, start: int, end: int, bank: list, climb: list,
         duration: float) -> Maneuver:
    """Integrate coordinated flight through bank / climb profiles [(duration s, value rad)]."""
    n = int(round(duration / SAMPLE_PERIOD))
    fine = np.arange(n * SUBSTEPS + 1) * (SAMPLE_PERIOD / SUBSTEPS)
    phi, phi_dot = _profile(bank, fine)
    gamma, _ = _profile(climb, fine)
    psi_dot = GRAVITY * np.tan(phi) / AIRSPEED
    h = SAMPLE_PERIOD / SUBSTEPS
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (psi_dot[1:] + psi_dot[:-1]) * h)])
    vel = AIRSPEED * np.column_stack([np.cos(gamma) * np.cos(psi), np.cos(gamma) * np.sin(psi),
                                      -np.sin(gamma)])
    pos = np.vstack([np.zeros(3), np.cumsum(0.5 * (vel[1:] + vel[:-1]) * h, axis=0)])
    k = slice(None, None, SUBSTEPS)
    return Maneuver(id=maneuver_id, name=name, kind=KIND_MANEUVER, start_trim=start,
                    end_trim=end, time=fine[k].copy(), position=pos[k].copy(),
                    heading=psi[k].copy(),
                    state=_x9(phi[k], phi_dot[k], gamma[k], psi[k], psi_dot[k]),
                    controls=_controls(phi[k], phi_dot[k], gamma[k]))


def _heading_change_hold(bank: float, target: float, roll_time: float) -> float:
    """Hold time [s] at `bank` so that roll-in, hold, roll-out turns by `target` [rad]."""
    t = np.linspace(0.0, 1.0, 2001) * roll_time
    phi, _ = _profile([(0.0, 0.0), (roll_time, bank)], t)
    turned = 2.0 * np.trapezoid(GRAVITY * np.tan(phi) / AIRSPEED, t)
    return max(0.0, (target - abs(turned)) / (GRAVITY * math.tan(abs(bank)) / AIRSPEED))


def synthetic_library() -> Library:
    """The library of the module docstring (deterministic)."""
    trims = [_trim(i, f'level_phi{b:+d}', math.radians(b), 0.0) for i, b in enumerate(LEVEL_BANKS)]
    trims.append(_trim(len(trims), 'climb_5deg', 0.0, CLIMB_ANGLE))
    trims.append(_trim(len(trims), 'descent_5deg', 0.0, -CLIMB_ANGLE))
    climb_id, descent_id = len(trims) - 2, len(trims) - 1
    specs = []  # (name, start, end, bank knots, climb knots, duration)
    for i, a in enumerate(LEVEL_BANKS):
        for j, b in enumerate(LEVEL_BANKS):
            if i != j and abs(a - b) <= 30:
                roll = math.radians(abs(a - b)) / ROLL_RATE
                specs.append((f'roll_{a:+d}_to_{b:+d}', i, j,
                              [(0.0, math.radians(a)), (roll, math.radians(b))],
                              [(0.0, 0.0)], roll + 0.3))
    for name, start, end, g0, g1 in (('pull_up', STRAIGHT, climb_id, 0.0, CLIMB_ANGLE),
                                     ('level_off_climb', climb_id, STRAIGHT, CLIMB_ANGLE, 0.0),
                                     ('push_over', STRAIGHT, descent_id, 0.0, -CLIMB_ANGLE),
                                     ('level_off_descent', descent_id, STRAIGHT, -CLIMB_ANGLE,
                                      0.0)):
        specs.append((name, start, end, [(0.0, 0.0)], [(0.0, g0), (1.5, g1)], 1.8))
    bank60, roll_in = math.radians(60.0), 1.4
    for change in (45, 90, 180):
        hold = _heading_change_hold(bank60, math.radians(change), roll_in)
        for side, sign in (('right', 1.0), ('left', -1.0)):
            specs.append((f'turn_{change}_{side}', STRAIGHT, STRAIGHT,
                          [(0.0, 0.0), (roll_in, sign * bank60), (hold, sign * bank60),
                           (roll_in, 0.0)], [(0.0, 0.0)], 2 * roll_in + hold + 0.3))
    bank45, roll45 = math.radians(45.0), 1.0
    for hold in (0.5, 1.5):
        for side, sign in (('right', 1.0), ('left', -1.0)):
            specs.append((f'sidestep_{side}_{hold:.1f}s', STRAIGHT, STRAIGHT,
                          [(0.0, 0.0), (roll45, sign * bank45), (hold, sign * bank45),
                           (2 * roll45, -sign * bank45), (hold, -sign * bank45),
                           (roll45, 0.0)], [(0.0, 0.0)], 4 * roll45 + 2 * hold + 0.3))
    maneuvers = [_fly(k, *spec) for k, spec in enumerate(specs)]
    for k, m in enumerate(maneuvers):  # name heading changes by what they achieve
        if m.name.startswith('turn_'):
            side = m.name.rsplit('_', 1)[1]
            name = f'turn_{abs(round(math.degrees(m.heading[-1])))}_{side}'
            maneuvers[k] = Maneuver(**{**m.__dict__, 'name': name})
    return Library(trims=tuple(trims), maneuvers=tuple(maneuvers), sample_period=SAMPLE_PERIOD,
                   fdm_hash='synthetic-kinematic', generator_version='tests.support 1')


def brute_force_connections(library: Library, t_ab_max: float = T_AB_MAX, stride: int = 2,
                            per_source: int = 6, weights: np.ndarray = WEIGHTS
                            ) -> ConnectionLibrary:
    """Eq. 1 connections by brute force: every `stride`-th sample of every maneuver against every
    sample of every other maneuver; keep t_ab < t_ab_max, the `per_source` best per source sample,
    and only targets that have samples left to fly (j < last)."""
    states = [m.state for m in library.maneuvers]
    owner = np.concatenate([np.full(len(s), k) for k, s in enumerate(states)])
    index = np.concatenate([np.arange(len(s)) for s in states])
    last = np.concatenate([np.full(len(s), len(s) - 1) for s in states])
    scaled = np.concatenate(states) * np.where(np.isfinite(weights), weights, 0.0)
    rows: list[tuple[int, int, int, int, float]] = []
    for a, state in enumerate(states):
        for i in range(0, len(state), stride):
            t_ab = np.linalg.norm(scaled - scaled[np.flatnonzero((owner == a) & (index == i))[0]],
                                  axis=1)
            ok = (owner != a) & (t_ab < t_ab_max) & (index < last)
            best = np.flatnonzero(ok)[np.argsort(t_ab[ok], kind='stable')[:per_source]]
            rows += [(a, i, int(owner[b]), int(index[b]), float(t_ab[b])) for b in best]
    arr = np.array([r[:4] for r in rows], dtype=np.int64).reshape(-1, 4)
    return from_pairs(library.library_id, library, arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3],
                      np.array([r[4] for r in rows]),
                      ConnectionSettings(threshold=t_ab_max, stride=stride), None)
