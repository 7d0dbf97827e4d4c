"""The paper's published linear model of the Drift at cruise, eq. 3 and eq. 4 (reference only).

Copied digit for digit from Sec. IV.A of the paper. Longitudinal x = [u w q theta],
inputs [de dT]; lateral x = [v p r phi], inputs [da dr]. These matrices have eigenvalues near
+58 rad/s (dw/dt = +53.35 w, dp/dt = +55.47 p): several signs are most likely printing errors, so
they are a yardstick for magnitudes, never the flight model (see `mi_fdm.linearize`).
"""

import numpy as np

A_LON = np.array([
    [-0.183, 0.460, -0.033, -9.81],
    [1.717, 53.35, 12.15, 0.00],
    [0.720, 28.50, -16.39, 0.00],
    [0.000, 0.000, 1.000, 0.00],
])
B_LON = np.array([
    [0.238, 2.839],
    [43.29, 0.533],
    [210.1, -0.126],
    [1.196, 0.000],
])
A_LAT = np.array([
    [-4.587, 1.761, -17.86, 9.81],
    [-5.657, 55.47, 2.626, 0.00],
    [-13.77, 19.50, 6.624, 0.00],
    [0.000, 0.000, 1.000, 0.00],
])
B_LAT = np.array([
    [-39.45, 29.69],
    [1135, -37.30],
    [411.6, -90.77],
    [6.789, -0.2346],
])
