"""Compile the flight model's numba kernels into their on-disk cache (`make setup` runs this).

The kernels are `@njit(cache=True)`: compiled once per checkout, then loaded from `__pycache__`
in well under a second. Without this step the first node or test processes of a fresh checkout
each compile them at their start, several seconds apiece and far more when several processes
compile at once (an FDM node then missed a 15 s start-up wait in a test).

Run: `python -m mi_fdm.compile_kernels`
"""

import time

import numpy as np

from mi_fdm.air import Air, AirSettings
from mi_fdm.simulator import Simulator, fly
from mi_fdm.trim import trim


def compile_kernels() -> None:
    """Call every kernel an FDM node or a flight runs once: the trim, a simulator step and an
    open-loop sequence in still air and in a turbulent wind, the turbulence filters."""
    level = trim(22.0)
    windy = Air.from_seed(AirSettings(wind_ned=(0.0, 3.0, 0.0), turbulence='moderate'), 0.01, 0)
    for air in (None, windy):
        simulator = Simulator(air=air)
        simulator.reset(level.state, level.controls)
        simulator.step(level.controls)
        simulator.observe()
        fly(level.state, level.controls, np.tile(level.controls, (2, 1)), air=air)


def main() -> int:
    started = time.monotonic()
    compile_kernels()
    print(f'mi_fdm: numba kernels compiled into their cache in {time.monotonic() - started:.1f} s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
