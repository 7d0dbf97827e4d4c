"""CasADi twin of `mi_fdm.model`'s still-air state derivative, for trajectory optimisation.

The same equations as `model.py` (Beard & McLain, "Small Unmanned Aircraft" (2012), eq. 3.14-3.17,
B.3-B.5, 4.6-4.16 with the sigmoid stall blend), written once more in CasADi symbols so IPOPT gets
exact derivatives. Every constant comes from `DriftParams` through `model.params_array` (the same
`FIELDS` layout) and from `mi_fdm.atmosphere`; tests/test_symbolic_model.py holds the two models
to 1e-9 on random states and controls, stall region included, so they cannot drift apart.

Still air only (the relative wind is the body velocity); the ISA troposphere only (below 11 km,
where the Drift always is). State (13,): [pn pe pd u v w e0 e1 e2 e3 p q r] (NED [m], FRD [m/s],
unit quaternion body-to-NED scalar first, FRD [rad/s]); controls (4,): [elevator aileron rudder
throttle] (rad, rad, rad, 0..1).
"""

import casadi as ca

from mi_fdm.atmosphere import (
    _EXPONENT,
    EARTH_RADIUS,
    GAS_CONSTANT,
    LAPSE_RATE,
    SEA_LEVEL_DENSITY,
    SEA_LEVEL_PRESSURE,
    SEA_LEVEL_TEMPERATURE,
    STANDARD_GRAVITY,
)
from mi_fdm.model import FIELDS, params_array
from mi_fdm.params import DRIFT, DriftParams


def _density(h):
    """ISA troposphere density [kg/m^3] at geometric altitude h [m] (atmosphere.density)."""
    hg = EARTH_RADIUS * h / (EARTH_RADIUS + h)
    temperature = SEA_LEVEL_TEMPERATURE - LAPSE_RATE * hg
    pressure = SEA_LEVEL_PRESSURE * (temperature / SEA_LEVEL_TEMPERATURE) ** _EXPONENT
    return pressure / (GAS_CONSTANT * temperature)


def _gravity(h):
    """Gravitational acceleration [m/s^2] at geometric altitude h [m] (atmosphere.gravity)."""
    ratio = EARTH_RADIUS / (EARTH_RADIUS + h)
    return STANDARD_GRAVITY * ratio * ratio


class SymbolicDrift:
    """The Drift's equations of motion as CasADi expressions of one `DriftParams`."""

    def __init__(self, params: DriftParams = DRIFT) -> None:
        values = params_array(params)
        self.params = params
        self.P = {name: float(values[i]) for i, name in enumerate(FIELDS)}

    def air_data(self, x):
        """Airspeed [m/s], alpha [rad], beta [rad] of state x (model.air_data; Va > 0)."""
        u, v, w = x[3], x[4], x[5]
        va = ca.sqrt(u * u + v * v + w * w)
        return va, ca.atan2(w, u), ca.asin(ca.fmin(1.0, ca.fmax(-1.0, v / va)))

    def lift_drag_coefficients(self, alpha):
        """CL(alpha), CD(alpha) [-] with the stall blend (model.lift_drag_coefficients)."""
        P = self.P
        m, a0 = P['stall_sharpness'], P['stall_alpha0']
        lo = ca.exp(-m * (alpha - a0))
        hi = ca.exp(m * (alpha + a0))
        sigma = (1.0 + lo + hi) / ((1.0 + lo) * (1.0 + hi))
        aspect = P['wing_span'] * P['wing_span'] / P['wing_area']
        cl_attached = P['CL0'] + P['CL_alpha'] * alpha
        sa = ca.sin(alpha)
        # sign(0) = 0 where copysign(1, 0) = 1: the plate term is 0 there either way (sin 0 = 0)
        cl_plate = 2.0 * ca.sign(alpha) * sa * sa * ca.cos(alpha)
        cd_attached = P['CD0'] + cl_attached * cl_attached / (ca.pi * P['oswald'] * aspect)
        cd_plate = P['CD0'] + P['CD_flat_plate'] * sa * sa
        return ((1.0 - sigma) * cl_attached + sigma * cl_plate,
                (1.0 - sigma) * cd_attached + sigma * cd_plate)

    def aero_thrust(self, x, c):
        """Aerodynamic + thrust body force [N] and moment [N m] (FRD), gravity excluded."""
        P = self.P
        va, alpha, beta = self.air_data(x)
        p, q, r = x[10], x[11], x[12]
        de, da, dr, dt = c[0], c[1], c[2], c[3]
        rho = _density(-x[2])
        S, b, ch = P['wing_area'], P['wing_span'], P['wing_chord']
        qs = 0.5 * rho * va * va * S
        ks = 0.25 * rho * va * S
        cl, cd = self.lift_drag_coefficients(alpha)
        lift = qs * (cl + P['CL_de'] * de) + ks * ch * P['CL_q'] * q
        drag = qs * cd
        cosa, sina = ca.cos(alpha), ca.sin(alpha)
        fx = -drag * cosa + lift * sina
        fz = -drag * sina - lift * cosa
        fy = qs * (P['CY_beta'] * beta + P['CY_da'] * da + P['CY_dr'] * dr) \
            + ks * b * (P['CY_p'] * p + P['CY_r'] * r)
        ml = qs * b * (P['Cl_beta'] * beta + P['Cl_da'] * da + P['Cl_dr'] * dr) \
            + ks * b * b * (P['Cl_p'] * p + P['Cl_r'] * r)
        mm = qs * ch * (P['Cm0'] + P['Cm_alpha'] * sina + P['Cm_de'] * de) \
            + ks * ch * ch * P['Cm_q'] * q
        mn = qs * b * (P['Cn_beta'] * beta + P['Cn_da'] * da + P['Cn_dr'] * dr) \
            + ks * b * b * (P['Cn_p'] * p + P['Cn_r'] * r)
        fx = fx + dt * P['thrust_to_weight'] * P['mass'] * STANDARD_GRAVITY * rho \
            / SEA_LEVEL_DENSITY
        return ca.vertcat(fx, fy, fz), ca.vertcat(ml, mm, mn)

    def load_factor(self, x, c):
        """Normal load factor n [-]: minus the body-z aerodynamic force over m g0 (1 in level
        flight, positive pulling up); thrust acts along body x and adds nothing."""
        force, _ = self.aero_thrust(x, c)
        return -force[2] / (self.P['mass'] * STANDARD_GRAVITY)

    def derivative(self, x, c):
        """dx/dt (13,) of state x under controls c (model.derivative), a CasADi column."""
        P = self.P
        force, moment = self.aero_thrust(x, c)
        u, v, w = x[3], x[4], x[5]
        e0, e1, e2, e3 = x[6], x[7], x[8], x[9]
        p, q, r = x[10], x[11], x[12]
        mg = P['mass'] * _gravity(-x[2])
        fx = force[0] + mg * 2.0 * (e1 * e3 - e2 * e0)
        fy = force[1] + mg * 2.0 * (e2 * e3 + e1 * e0)
        fz = force[2] + mg * (e3 * e3 + e0 * e0 - e1 * e1 - e2 * e2)
        ml, mm, mn = moment[0], moment[1], moment[2]
        m = P['mass']
        jx, jy, jz, jxz = P['Ixx'], P['Iyy'], P['Izz'], P['Ixz']
        gam = jx * jz - jxz * jxz
        g1 = jxz * (jx - jy + jz) / gam
        g2 = (jz * (jz - jy) + jxz * jxz) / gam
        g3, g4, g8 = jz / gam, jxz / gam, jx / gam
        g5, g6 = (jz - jx) / jy, jxz / jy
        g7 = ((jx - jy) * jx + jxz * jxz) / gam
        return ca.vertcat(
            (e1 * e1 + e0 * e0 - e2 * e2 - e3 * e3) * u + 2.0 * (e1 * e2 - e3 * e0) * v
            + 2.0 * (e1 * e3 + e2 * e0) * w,
            2.0 * (e1 * e2 + e3 * e0) * u + (e2 * e2 + e0 * e0 - e1 * e1 - e3 * e3) * v
            + 2.0 * (e2 * e3 - e1 * e0) * w,
            2.0 * (e1 * e3 - e2 * e0) * u + 2.0 * (e2 * e3 + e1 * e0) * v
            + (e3 * e3 + e0 * e0 - e1 * e1 - e2 * e2) * w,
            r * v - q * w + fx / m,
            p * w - r * u + fy / m,
            q * u - p * v + fz / m,
            0.5 * (-p * e1 - q * e2 - r * e3),
            0.5 * (p * e0 + r * e2 - q * e3),
            0.5 * (q * e0 - r * e1 + p * e3),
            0.5 * (r * e0 + q * e1 - p * e2),
            g1 * p * q - g2 * q * r + g3 * ml + g4 * mn,
            g5 * p * r - g6 * (p * p - r * r) + mm / jy,
            g7 * p * q - g1 * q * r + g4 * ml + g8 * mn,
        )

    def functions(self) -> tuple[ca.Function, ca.Function]:
        """CasADi Functions f(x, c) -> dx/dt (13,) and n(x, c) -> load factor, on SX symbols."""
        x, c = ca.SX.sym('x', 13), ca.SX.sym('c', 4)
        return (ca.Function('drift_derivative', [x, c], [self.derivative(x, c)]),
                ca.Function('drift_load_factor', [x, c], [self.load_factor(x, c)]))
