"""Barometric altitude: the pressure model the tracking filter's barometer update uses.

Static pressure falls with height; indoors (a few metres, one temperature) the isothermal
hypsometric equation holds to well under a centimetre per floor:
``h = H ln(p_ref / p)`` with the scale height ``H = R T / (g M)``
(R the gas constant, M the molar mass of dry air, g standard gravity, T the air temperature;
Wallace and Hobbs, *Atmospheric Science*, 2nd ed., 2006, eq. 3.29). ``p_ref`` is a fixed
reference (101 325 Pa): the day's sea-level pressure is unknown and drifts with the weather,
so the filter estimates the difference as a state, ``b_h = h - z`` (relative pressure: only
changes of ``h`` carry information about the height ``z``, the lamps fix ``b_h``). A 2 %
error of ``T`` scales a floor's 3.5 m by 7 cm.
"""

from __future__ import annotations

import math

R_GAS = 8.314462618  # J / (mol K)
M_AIR = 0.0289644  # kg / mol
G0 = 9.80665  # m / s^2
T_INDOOR_K = 293.15
P_REF_PA = 101_325.0


def scale_height(temperature_k: float = T_INDOOR_K) -> float:
    """``H = R T / (g M)``, metres (8.58 km at 20 °C)."""
    return R_GAS * temperature_k / (G0 * M_AIR)


def pressure_altitude(pressure_pa: float, temperature_k: float = T_INDOOR_K) -> float:
    """Height above the ``P_REF_PA`` surface, metres: ``H ln(p_ref / p)``."""
    return scale_height(temperature_k) * math.log(P_REF_PA / pressure_pa)


def altitude_sigma(pressure_pa: float, sigma_pa: float, temperature_k: float = T_INDOOR_K) -> float:
    """The altitude's sigma from the pressure's: ``|dh/dp| sigma_p = H sigma_p / p``."""
    return scale_height(temperature_k) * sigma_pa / pressure_pa


def pressure_at(altitude_m: float, temperature_k: float = T_INDOOR_K) -> float:
    """Inverse of :func:`pressure_altitude`."""
    return P_REF_PA * math.exp(-altitude_m / scale_height(temperature_k))
