"""Every number of the ZOHD Drift flight model, with its source or reasoning.

No public aerodynamic data exist for the Drift (a 250 g, 0.87 m span EPP foam FPV glider; the
paper, Sec. IV.A, only prints its linearization, eq. 3-4). The set below starts from published
small-UAV data (ANCHORS.md): the Aerosonde of Beard & McLain, "Small Unmanned Aircraft" (2012), ch.
4 and app. E (mavsim_public `aerosonde_parameters.py`) for the nondimensional lateral coefficients,
the EPP-FPV JSBSim model (ocereceda/JSBSim-UAVs, a foam airframe of the same construction, tuned to
flight tests) for the lift curve and stall, and Beard & McLain's stall blend. Aerosonde is used for
the lateral set because it is the only set with all of them and a conventional tail like the
Drift's (the Zagi is a flying wing). Mass and inertia do not carry over from either aircraft; they
are estimated for the Drift's size and then, with the pitch and yaw damping and control
coefficients, placed inside their physical ranges so that the dominant dimensional derivatives land
near the magnitudes of eq. 3-4, the only published trace of the real Drift (issue 3, point 3).
Nondimensional coefficients follow Beard & McLain's sign conventions, which are those of
mi_interfaces/msg/ControlSurfaces.msg. SI units, radians, body FRD axes.
"""

import dataclasses
import hashlib
import json
from dataclasses import dataclass

import numpy as np

from mi_fdm.errors import FdmError


@dataclass(frozen=True)
class DriftParams:
    """ZOHD Drift mass, geometry, aerodynamics, propulsion and actuator limits (SI, rad)."""

    # --- mass and inertia ---
    mass: float = 0.25  # [kg] paper Sec. IV.A (250 g)
    Ixx: float = 0.0070  # [kg m^2] ANCHORS check: ~40 % of the mass in the wing, m b^2/12
    Iyy: float = 0.0075  # [kg m^2] 0.64 m fuselage, battery and tail: gyration radius 0.17 m
    Izz: float = 0.0135  # [kg m^2] Ixx + Iyy - 2 sum(m z^2): flat airframe, a bit below the sum
    Ixz: float = 0.0003  # [kg m^2] principal axis 2.6 deg below body x: (Izz-Ixx) sin(5.2 deg)/2

    # --- geometry ---
    wing_area: float = 0.18  # [m^2] ~0.21 m root, 0.17 m tip chord over 0.87 m (AR 4.2)
    wing_span: float = 0.87  # [m] paper Sec. IV.A (34.25 in)
    wing_chord: float = 0.2069  # [m] mean chord = S / b
    oswald: float = 0.85  # [-] span efficiency of a tapered, polyhedral wing (Raymer 0.8-0.9)

    # --- lift, drag and stall (longitudinal forces) ---
    CL0: float = 0.10  # [-] flat-bottom foam section, small incidence (Zagi 0.09, Aerosonde 0.23)
    CL_alpha: float = 4.6  # [1/rad] EPP-FPV JSBSim slope ~4.6 (wing + tail, flight-test tuned)
    CL_q: float = 1.5  # [-] tail lift from pitch rate, -Cm_q c / l_t with l_t = 0.35 m = 1.7 c
    CL_de: float = 0.10  # [1/rad] tail lift per elevator, -Cm_de c / l_t (same tail arm)
    # CD0 is about half of a clean foam airframe's (0.015-0.04), but the paper's own figures leave
    # no choice: level 22 m/s with T/W 0.3 and its X_u = -0.183 1/s mean CD*S ~ 0.0017 m^2.
    CD0: float = 0.008  # [-] CD*S 0.00144 m^2: level flight to 28.8 m/s, X_u -0.173
    CD_flat_plate: float = 2.0  # [-] flat-plate normal force at 90 deg (Hoerner); post-stall drag
    stall_alpha0: float = 0.2705  # [rad] centre 15.5 deg: CL peaks 1.04 at 12.9 deg (EPP-FPV: 13)
    stall_sharpness: float = 50.0  # [1/rad] Beard & McLain sigmoid rate M (Aerosonde 50)

    # --- pitching moment ---
    Cm0: float = -0.005  # [-] zero elevator trims near cruise (alpha_trim ~ -0.7 deg)
    Cm_alpha: float = -0.38  # [1/rad] static margin 8 % with CL_alpha 4.6 (old Aerosonde -0.38)
    Cm_q: float = -2.4  # [-] tail volume 0.25, tail slope 3, arm 1.7 c: -2 V_H a_t l_t/c (+ wing)
    Cm_de: float = -0.17  # [1/rad] elevator ~1/4 of tail chord (tau 0.4): -a_t tau V_H

    # --- lateral-directional ---
    CY_beta: float = -0.47  # [1/rad] fuselage + fin; smaller than Aerosonde -0.98 (smaller fin)
    CY_p: float = 0.0  # [-] Aerosonde 0
    CY_r: float = 0.0  # [-] Aerosonde 0
    CY_da: float = 0.0  # [1/rad] ailerons make no side force (symmetric deflection)
    CY_dr: float = 0.06  # [1/rad] fin force per rudder, -Cn_dr b / l_v with l_v = 0.38 m
    Cl_beta: float = -0.13  # [1/rad] Aerosonde -0.13 (dihedral effect; the Drift has polyhedral)
    Cl_p: float = -0.45  # [-] ANCHORS check -0.45 (Aerosonde -0.51, EPP-FPV -0.47)
    Cl_r: float = 0.05  # [-] wing CL/4 at cruise plus fin above the roll axis
    Cl_da: float = 0.17  # [1/rad] Aerosonde 0.17 (EPP-FPV 0.25)
    Cl_dr: float = 0.005  # [1/rad] fin force 0.07 m above the CG: CY_dr z_v / b
    Cn_beta: float = 0.073  # [1/rad] Aerosonde 0.073 (weathercock stability)
    Cn_p: float = -0.01  # [-] wing -CL/8 at cruise minus the fin's share: small, negative
    Cn_r: float = -0.095  # [-] Aerosonde -0.095
    Cn_da: float = -0.01  # [1/rad] adverse aileron yaw, ~ -0.06 Cl_da
    Cn_dr: float = -0.026  # [1/rad] rudder on a small fin: positive rudder yaws nose left

    # --- propulsion ---
    thrust_to_weight: float = 0.3  # [-] paper Sec. IV.A; static, full throttle, sea level
    # Thrust T = throttle * thrust_to_weight * m g0 * rho / rho0 along body x through the CG: the
    # paper's X_dT = 2.839 m/s^2 per unit throttle at 22 m/s is 96 % of the static 2.94, so the
    # Drift model's thrust hardly falls with airspeed. Propeller torque and slipstream neglected.

    # --- actuators ---
    elevator_limit: float = 0.4363  # [rad] +-25 deg, = ControlSurfaces.msg ELEVATOR_LIMIT
    aileron_limit: float = 0.4363  # [rad] +-25 deg, = ControlSurfaces.msg AILERON_LIMIT
    rudder_limit: float = 0.4363  # [rad] +-25 deg, = ControlSurfaces.msg RUDDER_LIMIT
    throttle_min: float = 0.0  # [-] = ControlSurfaces.msg THROTTLE_MIN
    throttle_max: float = 1.0  # [-] = ControlSurfaces.msg THROTTLE_MAX
    surface_rate_limit: float = 8.7  # [rad/s] 9 g micro servo, 0.12 s / 60 deg (ES08MA class)
    throttle_rate_limit: float = 5.0  # [1/s] motor and prop spin-up, ~0.2 s from idle to full

    # --- environment ---
    ground_altitude: float = 0.0  # [m] terrain height above the NED origin; contact ends a flight


DRIFT = DriftParams()


def params_hash(params: DriftParams) -> str:
    """Stable sha256 hex digest of all field names and values (stored with generated libraries)."""
    fields = {f.name: repr(float(getattr(params, f.name))) for f in dataclasses.fields(params)}
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()


# --- model mismatch (issue 14 point 3) ---

AERO_FIELDS = (
    'CL0', 'CL_alpha', 'CL_q', 'CL_de', 'CD0',
    'Cm0', 'Cm_alpha', 'Cm_q', 'Cm_de',
    'CY_beta', 'CY_p', 'CY_r', 'CY_da', 'CY_dr',
    'Cl_beta', 'Cl_p', 'Cl_r', 'Cl_da', 'Cl_dr',
    'Cn_beta', 'Cn_p', 'Cn_r', 'Cn_da', 'Cn_dr',
)  # the aerodynamic derivatives a mismatch scales (not the stall shape or the flat plate)
INERTIA_FIELDS = ('Ixx', 'Iyy', 'Izz', 'Ixz')


class ParamsError(FdmError):
    """A parameter perturbation out of range."""


def perturbed_params(params: DriftParams, rng: np.random.Generator, aero: float = 0.15,
                     mass: float = 0.10, inertia: float = 0.10,
                     thrust: float = 0.10) -> DriftParams:
    """A seeded model mismatch: `params` with each factor drawn uniformly from [1 - f, 1 + f].

    aero: every coefficient of `AERO_FIELDS` scaled by its own factor (signs kept; zeros stay
    zero); mass: the mass; inertia: Ixx, Iyy, Izz and Ixz each by their own factor, redrawn
    (all four) until the principal moments satisfy the triangle inequalities of a rigid body
    (Ixx + Iyy >= Izz etc.) and Ixx Izz > Ixz^2; thrust: the static thrust T = T/W m g0 (so
    thrust_to_weight becomes T/W f_thrust / f_mass, the thrust independent of the mass draw).
    Geometry, stall shape, actuators and ground stay. Draw order (fixed, so a seed gives one
    aircraft): 24 aero, 1 mass, 4 inertia (per attempt), 1 thrust. The result's params_hash
    differs, so a library built for `params` refuses it as it refuses any other parameters.
    """
    for name, value in (('aero', aero), ('mass', mass), ('inertia', inertia),
                        ('thrust', thrust)):
        if not 0.0 <= value < 1.0:
            raise ParamsError(f'{name} perturbation must be in [0, 1), got {value}')
    changes = {name: getattr(params, name) * factor for name, factor in zip(
        AERO_FIELDS, rng.uniform(1.0 - aero, 1.0 + aero, len(AERO_FIELDS)), strict=True)}
    mass_factor = float(rng.uniform(1.0 - mass, 1.0 + mass))
    changes['mass'] = params.mass * mass_factor
    for _ in range(1000):
        jx, jy, jz, jxz = (getattr(params, name) * factor for name, factor in zip(
            INERTIA_FIELDS, rng.uniform(1.0 - inertia, 1.0 + inertia, 4), strict=True))
        if jx + jy >= jz and jy + jz >= jx and jz + jx >= jy and jx * jz > jxz * jxz:
            break
    else:
        raise ParamsError(f'no physical inertia within +-{inertia:.0%} in 1000 draws')
    changes.update(Ixx=jx, Iyy=jy, Izz=jz, Ixz=jxz)
    changes['thrust_to_weight'] = (params.thrust_to_weight
                                   * float(rng.uniform(1.0 - thrust, 1.0 + thrust)) / mass_factor)
    return dataclasses.replace(params, **{k: float(v) for k, v in changes.items()})
