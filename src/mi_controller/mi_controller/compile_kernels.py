"""Compile the controller's numba kernel (the path match of `Reference.closest_time`) into its
on-disk cache; `make setup` runs this beside mi_fdm.compile_kernels, for the same reason: without
it the first controller processes of a fresh checkout each compile it at their start.

Run: `python -m mi_controller.compile_kernels`
"""

import time

import numpy as np

from mi_controller.reference import Reference


def compile_kernels() -> None:
    """Match a point on a two-sample reference, past both of its ends (every branch)."""
    reference = Reference(time=[0.0, 1.0], position=[[0.0, 0.0, 0.0], [22.0, 0.0, 0.0]],
                          state=np.zeros((2, 9)), controls=np.zeros((2, 4)))
    reference.closest_time(np.array([11.0, 1.0, 0.0]), 0.5, 5.0)


if __name__ == '__main__':
    started = time.monotonic()
    compile_kernels()
    print(f'mi_controller: numba kernel compiled into its cache in '
          f'{time.monotonic() - started:.1f} s')
