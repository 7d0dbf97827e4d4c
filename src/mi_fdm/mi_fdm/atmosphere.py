"""ISA standard atmosphere (ISO 2533 / ICAO Doc 7488) and gravity versus geometric altitude.

Troposphere (lapse -6.5 K/km) to 11 km and the isothermal layer above it; the Drift never leaves
the first few hundred metres, the second layer only keeps the functions total. Scalar functions
compiled with numba so the flight model's derivative calls them directly; they work from Python
too. Altitude h [m] above mean sea level, positive up.
"""

import math

from numba import njit

SEA_LEVEL_TEMPERATURE = 288.15  # [K]
SEA_LEVEL_PRESSURE = 101325.0  # [Pa]
SEA_LEVEL_DENSITY = 1.225  # [kg/m^3]
STANDARD_GRAVITY = 9.80665  # [m/s^2]
GAS_CONSTANT = 287.05287  # [J/(kg K)] specific gas constant of dry air
LAPSE_RATE = 0.0065  # [K/m] troposphere
TROPOPAUSE = 11000.0  # [m]
EARTH_RADIUS = 6356766.0  # [m] ISA's nominal radius for geopotential altitude

_EXPONENT = STANDARD_GRAVITY / (GAS_CONSTANT * LAPSE_RATE)  # 5.2559
_T_TROPOPAUSE = SEA_LEVEL_TEMPERATURE - LAPSE_RATE * TROPOPAUSE
_P_TROPOPAUSE = SEA_LEVEL_PRESSURE * (_T_TROPOPAUSE / SEA_LEVEL_TEMPERATURE) ** _EXPONENT


@njit(cache=True)
def _geopotential(h: float) -> float:
    return EARTH_RADIUS * h / (EARTH_RADIUS + h)


@njit(cache=True)
def temperature(h: float) -> float:
    """Static air temperature [K] at geometric altitude h [m]."""
    hg = _geopotential(h)
    if hg < TROPOPAUSE:
        return SEA_LEVEL_TEMPERATURE - LAPSE_RATE * hg
    return _T_TROPOPAUSE


@njit(cache=True)
def pressure(h: float) -> float:
    """Static pressure [Pa] at geometric altitude h [m]."""
    hg = _geopotential(h)
    if hg < TROPOPAUSE:
        return SEA_LEVEL_PRESSURE * (temperature(h) / SEA_LEVEL_TEMPERATURE) ** _EXPONENT
    return _P_TROPOPAUSE * math.exp(-STANDARD_GRAVITY * (hg - TROPOPAUSE)
                                    / (GAS_CONSTANT * _T_TROPOPAUSE))


@njit(cache=True)
def density(h: float) -> float:
    """Air density [kg/m^3] at geometric altitude h [m] (ideal gas, p / (R T))."""
    return pressure(h) / (GAS_CONSTANT * temperature(h))


@njit(cache=True)
def gravity(h: float) -> float:
    """Gravitational acceleration [m/s^2] at geometric altitude h [m] (inverse square law)."""
    ratio = EARTH_RADIUS / (EARTH_RADIUS + h)
    return STANDARD_GRAVITY * ratio * ratio
