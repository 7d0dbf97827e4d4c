"""The engines that can fly the Drift: mi_fdm's own Simulator, or JSBSim (issue 17 point 3).

`simulator_factory(backend, aircraft)` returns what FlightSession, FdmTracker and the
experiments call as `make_simulator(params=..., dt=..., air=...)`: `mi_fdm.simulator.Simulator`
for 'mi_fdm', or `mi_fdm.jsbsim_backend.JsbsimSimulator` for 'jsbsim' flying `aircraft` (a
JSBSim aircraft XML file; '' or None = the Drift exported from the parameters). The factory is
picklable (worker processes build their simulators from it); JSBSim itself is imported only
when a JsbsimSimulator is built.
"""

import functools
from collections.abc import Callable
from pathlib import Path

from mi_fdm.errors import FdmError
from mi_fdm.simulator import Simulator

BACKENDS = ('mi_fdm', 'jsbsim')


def check_backend(backend: str, aircraft: str | Path | None = None) -> None:
    """Raise FdmError (one line) for an unknown backend, or an aircraft file without jsbsim."""
    if backend not in BACKENDS:
        raise FdmError(f'backend must be one of {BACKENDS}, got {backend!r}')
    if aircraft and backend != 'jsbsim':
        raise FdmError(f'a JSBSim aircraft file ({aircraft}) needs backend jsbsim, '
                       f'not {backend!r}')


def simulator_factory(backend: str = 'mi_fdm',
                      aircraft: str | Path | None = None) -> Callable[..., Simulator]:
    """`make_simulator(params=..., dt=..., air=...)` of `backend` (module docstring)."""
    check_backend(backend, aircraft)
    if backend == 'mi_fdm':
        return Simulator
    from mi_fdm.jsbsim_backend import JsbsimSimulator

    return functools.partial(JsbsimSimulator, aircraft=Path(aircraft) if aircraft else None)
