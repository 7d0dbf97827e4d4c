"""JSBSim aircraft file of the Drift written from `DriftParams`: the model of `mi_fdm.model` as
JSBSim <function>s, so an engine we did not write flies the same aircraft (issue 17).

What the file holds, and how it maps onto `mi_fdm.model._forces_moments`:

- mass and inertia; JSBSim reads <ixz> with the opposite sign of Beard & McLain's Jxz (its
  default negated cross products), so the file holds -Ixz, which makes JSBSim's pdot and rdot
  ours (tests/test_references.py); CG, aerodynamic reference point and visual reference point
  all at the structural origin, so no moment transfer;
- the lift and drag of eq. 4.6-4.10 with the stall sigmoid blend towards the flat plate, the
  drag polar and the flat-plate drag, in stability axes (alpha only), written as body forces X
  and Z; side force and the three moments in body axes; rate terms with JSBSim's b/2V
  (aero/bi2vel) and c/2V (aero/ci2vel); the pitching moment with sin(alpha) as ours;
- thrust T = throttle * T/W * m g0 * rho / rho0 along body x through the CG, as an external
  force whose magnitude is a function (atmosphere/sigma is JSBSim's rho / rho_SL);
- controls are properties the caller sets, in our units and signs (no JSBSim flight control
  system; the actuator limits and rates stay in the simulator, as in `mi_fdm.simulator`):
  `CONTROL_PROPERTIES`.

A planet file (`write_planet`) makes JSBSim's Earth the one of `mi_fdm.atmosphere`: a sphere of
ISA's radius 6,356,766 m, not rotating, gravity GM / r^2 with GM = g0 R^2 (JSBSim's standard
gravity model), so g(h) is ours exactly. JSBSim's standard atmosphere is the 1976 US standard,
identical to our ISA below 11 km (geopotential altitude with the same radius). What remains is
the round Earth: over the 5 s responses the local vertical turns by 110 m / R = 2e-5 rad.
"""

import math
from pathlib import Path
from xml.sax.saxutils import escape

from mi_common.fileio import atomic_write
from mi_fdm.atmosphere import EARTH_RADIUS, STANDARD_GRAVITY
from mi_fdm.params import DRIFT, DriftParams, params_hash

MODEL_NAME = 'mi_drift'
PLANET_FILE = 'flat_earth_isa.xml'
FOOT = 0.3048  # [m]
NEWTON_PER_LBF = 4.4482216152605  # [N]
# Properties the caller sets: [elevator aileron rudder throttle], rad, rad, rad, 0..1.
CONTROL_PROPERTIES = ('fcs/mi/elevator-rad', 'fcs/mi/aileron-rad', 'fcs/mi/rudder-rad',
                      'fcs/mi/throttle-norm')

ALPHA = '<property>aero/alpha-rad</property>'
BETA = '<property>aero/beta-rad</property>'
QS = '<property>aero/qbar-psf</property><property>metrics/Sw-sqft</property>'
SPAN = '<property>metrics/bw-ft</property>'
CHORD = '<property>metrics/cbarw-ft</property>'
BI2V = '<property>aero/bi2vel</property>'
CI2V = '<property>aero/ci2vel</property>'
P, Q, R = ('<property>velocities/p-aero-rad_sec</property>',
           '<property>velocities/q-aero-rad_sec</property>',
           '<property>velocities/r-aero-rad_sec</property>')
DE, DA, DR, DT = (f'<property>{name}</property>' for name in CONTROL_PROPERTIES)


def _v(value: float) -> str:
    return f'<value>{value!r}</value>'


def _p(name: str) -> str:
    return f'<property>aero/mi/{name}</property>'


def _function(name: str, body: str, description: str) -> str:
    return (f'    <function name="aero/mi/{name}">\n      <description>{escape(description)}'
            f'</description>\n      {body}\n    </function>\n')


def _product(*terms: str) -> str:
    return '<product>' + ''.join(terms) + '</product>'


def _sum(*terms: str) -> str:
    return '<sum>' + ''.join(terms) + '</sum>'


def aircraft_xml(params: DriftParams = DRIFT) -> str:
    """The JSBSim <fdm_config> text of the Drift of `params` (module docstring)."""
    k = params
    aspect = k.wing_span ** 2 / k.wing_area
    weight_lbf = k.mass * STANDARD_GRAVITY / NEWTON_PER_LBF
    sin2 = f'<pow><sin>{ALPHA}</sin>{_v(2.0)}</pow>'
    alpha_minus = f'<difference>{ALPHA}{_v(k.stall_alpha0)}</difference>'
    alpha_plus = _sum(ALPHA, _v(k.stall_alpha0))
    functions = ''.join((
        _function('lo', '<exp>' + _product(_v(-k.stall_sharpness), alpha_minus) + '</exp>',
                  'exp(-M (alpha - alpha0)), Beard & McLain eq. 4.10'),
        _function('hi', '<exp>' + _product(_v(k.stall_sharpness), alpha_plus) + '</exp>',
                  'exp(M (alpha + alpha0))'),
        _function('sigma', '<quotient>' + _sum(_v(1.0), _p('lo'), _p('hi'))
                  + _product(_sum(_v(1.0), _p('lo')), _sum(_v(1.0), _p('hi')))
                  + '</quotient>', 'stall blend sigma(alpha): 0 attached, 1 stalled'),
        _function('cl-attached', _sum(_v(k.CL0), _product(_v(k.CL_alpha), ALPHA)),
                  'CL0 + CL_alpha alpha'),
        _function('cl-plate', _product(_v(2.0), f'<sign>{ALPHA}</sign>', sin2,
                                       f'<cos>{ALPHA}</cos>'),
                  'flat plate 2 sign(alpha) sin^2 alpha cos alpha, eq. 4.9'),
        _function('cd-attached', _sum(_v(k.CD0), _product(
            _v(1.0 / (math.pi * k.oswald * aspect)), _p('cl-attached'), _p('cl-attached'))),
                  'CD0 + CL^2 / (pi e AR)'),
        _function('cd-plate', _sum(_v(k.CD0), _product(_v(k.CD_flat_plate), sin2)),
                  'CD0 + CD_flat_plate sin^2 alpha'),
        _function('cl', _sum(
            _product(f'<difference>{_v(1.0)}{_p("sigma")}</difference>', _p('cl-attached')),
            _product(_p('sigma'), _p('cl-plate'))), 'blended static CL'),
        _function('cd', _sum(
            _product(f'<difference>{_v(1.0)}{_p("sigma")}</difference>', _p('cd-attached')),
            _product(_p('sigma'), _p('cd-plate'))), 'blended static CD'),
        _function('lift-lbf', _product(QS, _sum(_p('cl'), _product(_v(k.CL_de), DE),
                                                 _product(_v(k.CL_q), CI2V, Q))),
                  'qbar S (CL + CL_de de + CL_q q c/2V)'),
        _function('drag-lbf', _product(QS, _p('cd')), 'qbar S CD'),
    ))
    fx = ('<difference>' + _product(_p('lift-lbf'), f'<sin>{ALPHA}</sin>')
          + _product(_p('drag-lbf'), f'<cos>{ALPHA}</cos>') + '</difference>')
    fz = ('<difference>' + _product(_v(-1.0), _p('drag-lbf'), f'<sin>{ALPHA}</sin>')
          + _product(_p('lift-lbf'), f'<cos>{ALPHA}</cos>') + '</difference>')
    fy = _product(QS, _sum(_product(_v(k.CY_beta), BETA), _product(_v(k.CY_da), DA),
                           _product(_v(k.CY_dr), DR),
                           _product(BI2V, _sum(_product(_v(k.CY_p), P),
                                               _product(_v(k.CY_r), R)))))
    roll = _product(QS, SPAN, _sum(_product(_v(k.Cl_beta), BETA), _product(_v(k.Cl_da), DA),
                                   _product(_v(k.Cl_dr), DR),
                                   _product(BI2V, _sum(_product(_v(k.Cl_p), P),
                                                       _product(_v(k.Cl_r), R)))))
    pitch = _product(QS, CHORD, _sum(_v(k.Cm0), _product(_v(k.Cm_alpha), f'<sin>{ALPHA}</sin>'),
                                     _product(_v(k.Cm_de), DE), _product(_v(k.Cm_q), CI2V, Q)))
    yaw = _product(QS, SPAN, _sum(_product(_v(k.Cn_beta), BETA), _product(_v(k.Cn_da), DA),
                                  _product(_v(k.Cn_dr), DR),
                                  _product(BI2V, _sum(_product(_v(k.Cn_p), P),
                                                      _product(_v(k.Cn_r), R)))))

    def axis(name: str, body: str, description: str) -> str:
        return (f'    <axis name="{name}">\n      <function name="aero/mi/{name.lower()}">\n'
                f'        <description>{escape(description)}</description>\n        {body}\n'
                '      </function>\n    </axis>\n')

    axes = ''.join((axis('X', fx, 'body X force [lbf]: -D cos(alpha) + L sin(alpha)'),
                    axis('Y', fy, 'side force [lbf]'),
                    axis('Z', fz, 'body Z force [lbf]: -D sin(alpha) - L cos(alpha)'),
                    axis('ROLL', roll, 'rolling moment [lbf ft]'),
                    axis('PITCH', pitch, 'pitching moment [lbf ft]'),
                    axis('YAW', yaw, 'yawing moment [lbf ft]')))
    declared = ''.join(f'    <property value="0">{name}</property>\n'
                       for name in CONTROL_PROPERTIES)
    origin = '<x>0</x> <y>0</y> <z>0</z>'
    return f'''<?xml version="1.0"?>
<!-- Written by `mi fdm export-jsbsim` from mi_fdm.params.DriftParams (params hash
     {params_hash(params)}); edit DriftParams, not this file. -->
<fdm_config name="{MODEL_NAME}" version="2.0" release="ALPHA">
  <fileheader>
    <author>Maneuver Interruption maintainers (generated)</author>
    <description>ZOHD Drift, the model of mi_fdm.model (Beard and McLain ch. 4 build-up with the
      sigmoid stall blend), for comparison with mi_fdm and as a JSBSim backend</description>
  </fileheader>
  <metrics>
    <wingarea unit="M2">{k.wing_area!r}</wingarea>
    <wingspan unit="M">{k.wing_span!r}</wingspan>
    <chord unit="M">{k.wing_chord!r}</chord>
    <location name="AERORP" unit="M">{origin}</location>
    <location name="EYEPOINT" unit="M">{origin}</location>
    <location name="VRP" unit="M">{origin}</location>
  </metrics>
  <mass_balance>
    <ixx unit="KG*M2">{k.Ixx!r}</ixx>
    <iyy unit="KG*M2">{k.Iyy!r}</iyy>
    <izz unit="KG*M2">{k.Izz!r}</izz>
    <ixz unit="KG*M2">{-k.Ixz!r}</ixz>
    <emptywt unit="KG">{k.mass!r}</emptywt>
    <location name="CG" unit="M">{origin}</location>
  </mass_balance>
  <!-- no contacts: touching the ground ends a flight in the simulator, as in mi_fdm -->
  <ground_reactions/>
  <external_reactions>
    <force name="thrust" frame="BODY">
      <function>
        <description>throttle T/W m g0 rho/rho0 [lbf], mi_fdm.params thrust model</description>
        {_product(_v(k.thrust_to_weight * weight_lbf), DT,
                  '<property>atmosphere/sigma</property>')}
      </function>
      <location unit="M">{origin}</location>
      <direction><x>1</x> <y>0</y> <z>0</z></direction>
    </force>
  </external_reactions>
  <aerodynamics>
{declared}{functions}{axes}  </aerodynamics>
</fdm_config>
'''


def planet_xml() -> str:
    """JSBSim planet: ISA's spherical Earth, not rotating, gravity g0 (R / (R + h))^2."""
    gm_ft3 = STANDARD_GRAVITY * EARTH_RADIUS ** 2 / FOOT ** 3
    return f'''<?xml version="1.0"?>
<!-- mi_fdm.atmosphere's Earth for JSBSim: sphere of ISA radius, no rotation, GM = g0 R^2. -->
<planet name="mi_fdm flat-gravity Earth">
  <semimajor_axis unit="M">{EARTH_RADIUS!r}</semimajor_axis>
  <semiminor_axis unit="M">{EARTH_RADIUS!r}</semiminor_axis>
  <rotation_rate unit="RAD/SEC">0.0</rotation_rate>
  <GM unit="FT3/SEC2">{gm_ft3!r}</GM>
  <J2>0.0</J2>
</planet>
'''


def export(directory: Path, params: DriftParams = DRIFT, overwrite: bool = False) -> Path:
    """Write <directory>/aircraft/mi_drift/mi_drift.xml and the planet file beside it (atomic);
    returns the aircraft file. JSBSim's root is `directory`."""
    aircraft = Path(directory) / 'aircraft' / MODEL_NAME / f'{MODEL_NAME}.xml'
    atomic_write(aircraft, lambda f: f.write(aircraft_xml(params).encode()), overwrite)
    atomic_write(aircraft.parent / PLANET_FILE, lambda f: f.write(planet_xml().encode()),
                 overwrite)
    return aircraft
