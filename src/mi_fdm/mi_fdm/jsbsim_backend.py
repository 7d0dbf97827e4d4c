"""JSBSim-backed simulator with the interface of `mi_fdm.simulator.Simulator` (issue 17).

JSBSim (the engine of FlightGear and ArduPilot's SITL) flies an aircraft file: by default the
Drift exported from `DriftParams` (`mi_fdm.jsbsim_export`), or a user's own. The actuators stay
ours: each step the command is checked, clamped to the deflection limits and moved at most
rate_limit * dt, exactly as `Simulator` does, and the actual positions are written to the
aircraft's control properties (`ControlMap`) and held over the step, which JSBSim integrates in
`substeps` steps (Adams-Bashforth 3 for rates and positions).

Earth: the planet file of `jsbsim_export` (a non-rotating sphere of ISA's radius, gravity
g0 (R / (R + h))^2, JSBSim's 1976 standard atmosphere = our ISA below 11 km). The 13-state is
read back in our frame: NED position from latitude, longitude and altitude about the origin at
latitude 0, longitude 0 (arc lengths on the sphere), body velocity, the quaternion of JSBSim's
Euler angles relative to its local NED frame (which turns from ours by distance / R, 2e-5 rad
per 100 m), inertial body rates. `restore` restarts JSBSim's multistep integrators from the
state, so unlike `Simulator` a restored run is not bit-identical to an uninterrupted one.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mi_common.frames import euler_to_quat, quat_to_euler
from mi_fdm.air import ROW, Air
from mi_fdm.atmosphere import EARTH_RADIUS
from mi_fdm.errors import (
    DivergedError,
    FdmError,
    GroundContactError,
    InvalidCommandError,
)
from mi_fdm.jsbsim_export import CONTROL_PROPERTIES, MODEL_NAME, PLANET_FILE, export, planet_xml
from mi_fdm.model import air_data
from mi_fdm.params import DRIFT, DriftParams
from mi_fdm.simulator import EngineState, Observation, observe_state

FOOT = 0.3048  # [m]
ADAMS_BASHFORTH_3 = 4  # JSBSim's eIntegrateType


class JsbsimLoadError(FdmError):
    """JSBSim cannot load the aircraft (or planet) file; the message names the file."""


@dataclass(frozen=True)
class ControlMap:
    """JSBSim property per control [elevator aileron rudder throttle] and the factor from our
    unit (rad, rad, rad, 0..1) to the property's; defaults fit the exported Drift."""

    properties: tuple[str, str, str, str] = CONTROL_PROPERTIES
    scales: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        if len(self.properties) != 4 or len(self.scales) != 4:
            raise ValueError('ControlMap needs four properties and four scales')


def load_fdm(aircraft: Path, planet: Path | None, dt: float):
    """FGFDMExec with `aircraft` (an aircraft XML file) loaded on `planet`; JsbsimLoadError in
    one line for a file JSBSim cannot load."""
    import jsbsim

    aircraft = Path(aircraft)
    if not aircraft.is_file():
        raise JsbsimLoadError(f'{aircraft}: no such JSBSim aircraft file')
    jsbsim.FGJSBBase().debug_lvl = 0  # JSBSim's start-up banner and load echo
    root = Path(jsbsim.get_default_root_dir())
    with _captured_output() as said:
        fdm = jsbsim.FGFDMExec(str(root))
        fdm.set_debug_level(0)
        try:
            planet_ok = planet is None or fdm.load_planet(str(planet), False)
            loaded = planet_ok and fdm.load_model_with_paths(
                aircraft.stem, str(aircraft.parent), str(root / 'engine'),
                str(root / 'systems'), False)
            error = None
        except Exception as raised:  # JSBSim raises BaseError/RuntimeError for broken XML
            planet_ok, loaded, error = True, False, raised
    if not planet_ok:
        raise JsbsimLoadError(f'{planet}: JSBSim cannot load this planet file'
                              f'{_reason(None, said)}')
    if not loaded:
        raise JsbsimLoadError(f'{aircraft}: JSBSim cannot load this aircraft file'
                              f'{_reason(error, said)}')
    fdm['simulation/gravity-model'] = 0  # GM / r^2 of the planet file
    for name in ('rate/rotational', 'rate/translational', 'position/rotational',
                 'position/translational'):
        fdm[f'simulation/integrator/{name}'] = ADAMS_BASHFORTH_3
    fdm.set_dt(dt)
    return fdm


@contextlib.contextmanager
def _captured_output():
    """Collect what JSBSim's C++ writes to stdout and stderr (file descriptors 1 and 2) while
    loading, so a broken file gives one line of ours instead of its multi-line echo."""
    said: list[str] = []
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with tempfile.TemporaryFile(mode='w+b') as sink:
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        try:
            yield said
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            sink.seek(0)
            said.extend(line.strip() for line in
                        sink.read().decode(errors='replace').splitlines() if line.strip())


def _reason(error: Exception | None, said: list[str]) -> str:
    text = ' '.join(str(error).split()) if error is not None else ''
    if not text:
        text = '; '.join(line for line in said if 'JSBSim' not in line)[-300:]
    return f' ({text})' if text else ''


class JsbsimSimulator(EngineState):
    """Fixed-step flight of a JSBSim aircraft with our actuator limits; `Simulator`'s interface.

    `air`: None or a calm mi_fdm.air.Air (still air only). `aircraft`: a JSBSim aircraft XML
    file, or None for the Drift exported from `params`
    (into a temporary directory owned by this object). `params` gives the actuator limits and
    the ground altitude either way. dt [s] is the step of `step`; JSBSim runs `substeps` per
    step. `controls_map` names the aircraft's control properties (`ControlMap`).
    """

    def __init__(self, params: DriftParams = DRIFT, dt: float = 0.01, air: Air | None = None, *,
                 aircraft: Path | str | None = None, substeps: int = 10,
                 controls_map: ControlMap = ControlMap()) -> None:
        if not dt > 0.0:
            raise ValueError(f'dt must be positive, got {dt}')
        if air is not None and not air.calm:
            raise ValueError('the JSBSim backend flies in still air only (air must be None or '
                             'calm)')
        self.air = air
        if substeps < 1:
            raise ValueError(f'substeps must be >= 1, got {substeps}')
        self.params = params
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.controls_map = controls_map
        self._tmp = tempfile.TemporaryDirectory(prefix='mi_jsbsim_')
        if aircraft is None:
            aircraft = export(Path(self._tmp.name), params)
            planet = aircraft.parent / PLANET_FILE
        else:
            planet = Path(self._tmp.name) / PLANET_FILE
            planet.write_text(planet_xml())
        self.aircraft = Path(aircraft)
        self._fdm = load_fdm(self.aircraft, planet, self.dt / self.substeps)
        p = params
        self._low = np.array([-p.elevator_limit, -p.aileron_limit, -p.rudder_limit,
                              p.throttle_min])
        self._high = np.array([p.elevator_limit, p.aileron_limit, p.rudder_limit,
                               p.throttle_max])
        self._rate = np.array([p.surface_rate_limit] * 3 + [p.throttle_rate_limit])
        self._c = np.zeros(4)
        self._x = np.zeros(13)
        self._x[6] = 1.0
        self._step_index = 0
        self._clamped_count = 0
        self.reset(self._x, self._c)

    @property
    def model_name(self) -> str:
        """The <fdm_config name> JSBSim loaded (mi_drift for the exported Drift)."""
        return self._fdm.get_model_name() or MODEL_NAME

    def _set_controls(self, c: np.ndarray) -> None:
        for name, scale, value in zip(self.controls_map.properties, self.controls_map.scales, c,
                                      strict=True):
            self._fdm[name] = scale * float(value)

    def _initialise(self, x: np.ndarray, c: np.ndarray) -> None:
        fdm = self._fdm
        phi, theta, psi = quat_to_euler(x[6:10])
        latitude = x[0] / EARTH_RADIUS
        fdm['ic/lat-geod-rad'] = latitude
        fdm['ic/long-gc-rad'] = x[1] / (EARTH_RADIUS * math.cos(latitude))
        fdm['ic/h-sl-ft'] = -x[2] / FOOT
        fdm['ic/u-fps'], fdm['ic/v-fps'], fdm['ic/w-fps'] = x[3] / FOOT, x[4] / FOOT, x[5] / FOOT
        fdm['ic/phi-rad'], fdm['ic/theta-rad'], fdm['ic/psi-true-rad'] = phi, theta, psi
        fdm['ic/p-rad_sec'], fdm['ic/q-rad_sec'], fdm['ic/r-rad_sec'] = x[10], x[11], x[12]
        self._set_controls(c)
        if not fdm.run_ic():
            raise DivergedError('JSBSim refused the initial condition')
        self._x = self._read_state()
        self._c = c.copy()

    def _read_state(self) -> np.ndarray:
        fdm = self._fdm
        x = np.empty(13)
        latitude = fdm['position/lat-geod-rad']
        x[0] = latitude * EARTH_RADIUS
        x[1] = fdm['position/long-gc-rad'] * EARTH_RADIUS * math.cos(latitude)
        x[2] = -fdm['position/h-sl-ft'] * FOOT
        x[3:6] = (fdm['velocities/u-fps'] * FOOT, fdm['velocities/v-fps'] * FOOT,
                  fdm['velocities/w-fps'] * FOOT)
        x[6:10] = euler_to_quat(fdm['attitude/phi-rad'], fdm['attitude/theta-rad'],
                                fdm['attitude/psi-rad'])
        x[10:13] = (fdm['velocities/p-rad_sec'], fdm['velocities/q-rad_sec'],
                    fdm['velocities/r-rad_sec'])
        return x

    def _checked(self, state: np.ndarray, controls: np.ndarray, what: str):
        x = np.array(state, dtype=np.float64).reshape(13)
        c = np.array(controls, dtype=np.float64).reshape(4)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(c))):
            raise InvalidCommandError(f'{what} state or controls not finite')
        return x, c

    def reset(self, state: np.ndarray, controls: np.ndarray) -> None:
        """Start from a 13-state and actual controls (4,) within limits; time and step go to 0."""
        x, c = self._checked(state, controls, 'reset')
        if np.any(c < self._low) or np.any(c > self._high):
            raise InvalidCommandError(f'reset controls {c.tolist()} outside the actuator limits')
        x[6:10] /= np.linalg.norm(x[6:10])
        self._initialise(x, c)
        self._step_index = 0
        self._clamped_count = 0

    def restore(self, state: np.ndarray, controls: np.ndarray, step_index: int,
                clamped_count: int = 0) -> None:
        """Continue from a checkpoint's state and actual controls at `step_index` (JSBSim's
        integrators restart there: close to, not bit for bit, the uninterrupted run)."""
        x, c = self._checked(state, controls, 'restored')
        if step_index < 0:
            raise ValueError(f'step_index must be >= 0, got {step_index}')
        self._initialise(x, c)
        self._step_index = int(step_index)
        self._clamped_count = int(clamped_count)

    def step(self, command: np.ndarray) -> None:
        """Advance one dt under command (4,); raises InvalidCommand/Diverged/GroundContactError
        and then leaves state and controls at their last good values."""
        cmd = np.asarray(command, dtype=np.float64)
        if cmd.shape != (4,):
            raise InvalidCommandError(f'command must have shape (4,), got {cmd.shape}')
        if not np.all(np.isfinite(cmd)):
            raise InvalidCommandError(f'non-finite command {cmd.tolist()}')
        target = np.clip(cmd, self._low, self._high)
        clamped = bool(np.any(target != cmd))
        limit = self._rate * self.dt
        actual = self._c + np.clip(target - self._c, -limit, limit)
        self._set_controls(actual)
        for _ in range(self.substeps):
            self._fdm.run()
        x = self._read_state()
        time = self.time + self.dt
        if not np.all(np.isfinite(x)):
            self._initialise(self._x, self._c)
            raise DivergedError(f'state became non-finite at t = {time:.3f} s')
        if -x[2] <= self.params.ground_altitude:
            self._initialise(self._x, self._c)
            raise GroundContactError(f'ground contact at t = {time:.3f} s')
        self._x, self._c = x, actual
        self._step_index += 1
        self._clamped_count += clamped

    def air_row(self) -> np.ndarray:
        """Air row (9,) the next step flies in: zeros, still air (mi_fdm.air)."""
        return np.zeros(ROW)

    def air_data(self) -> tuple[float, float, float]:
        """Airspeed [m/s], alpha [rad] and beta [rad] of the current state (still air)."""
        return air_data(self._x)

    def observe(self) -> Observation:
        """Observation of the current state (still air)."""
        return observe_state(self._x, self.time)

    def derivative(self, state: np.ndarray, controls: np.ndarray) -> np.ndarray:
        """JSBSim's [udot vdot wdot pdot qdot rdot pd_dot] [m/s^2, rad/s^2, m/s] at a state and
        actual controls (for a trim of the JSBSim model); leaves the simulator reset there."""
        x, c = self._checked(state, controls, 'derivative')
        self._initialise(x, c)
        self._step_index = 0
        fdm = self._fdm
        return np.array([fdm['accelerations/udot-ft_sec2'] * FOOT,
                         fdm['accelerations/vdot-ft_sec2'] * FOOT,
                         fdm['accelerations/wdot-ft_sec2'] * FOOT,
                         fdm['accelerations/pdot-rad_sec2'], fdm['accelerations/qdot-rad_sec2'],
                         fdm['accelerations/rdot-rad_sec2'],
                         -fdm['velocities/h-dot-fps'] * FOOT])
