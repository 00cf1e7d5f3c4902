"""The ISA standard atmosphere's troposphere: static pressure <-> pressure altitude (pure math).

The one pressure/altitude conversion of shipnav (the simulated barometer, the estimators and the
log readers use it). ICAO / ISA (ISO 2533) below 11 km, as PX4 computes ``vehicle_air_data.baro_alt_meter``:

    p(h) = p0 (1 - L h / T0) ^ (g0 M / (R L)),      h(p) = T0 / L (1 - (p / p0) ^ (R L / (g0 M))),

with ``T0 = 288.15 K``, ``L = 0.0065 K/m``, ``g0`` standard gravity (``shipnav.frames.GRAVITY_MPS2``), ``M = 0.0289644 kg/mol``,
``R = 8.31432 J/(mol K)`` and ``p0 = 101325 Pa`` (or a QNH). ``h`` is the pressure altitude, m above
the level where the pressure is ``p0``; near sea level 1 m of height is about 12 Pa.
"""

from __future__ import annotations

import math

from shipnav.frames import GRAVITY_MPS2

__all__ = [
    "ISA_LAPSE_RATE_K_PER_M",
    "ISA_SEA_LEVEL_PRESSURE_PA",
    "ISA_SEA_LEVEL_TEMPERATURE_K",
    "altitude_from_pressure",
    "pressure_from_altitude",
    "pressure_per_metre",
]

ISA_SEA_LEVEL_PRESSURE_PA = 101325.0
ISA_SEA_LEVEL_TEMPERATURE_K = 288.15
ISA_LAPSE_RATE_K_PER_M = 0.0065
_M_AIR = 0.0289644  # molar mass of dry air, kg/mol
_R_GAS = 8.31432  # universal gas constant as ISA takes it, J/(mol K)
_EXPONENT = GRAVITY_MPS2 * _M_AIR / (_R_GAS * ISA_LAPSE_RATE_K_PER_M)  # 5.25588
_H_SCALE = ISA_SEA_LEVEL_TEMPERATURE_K / ISA_LAPSE_RATE_K_PER_M  # 44330.8 m


def pressure_from_altitude(altitude_m: float, sea_level_pa: float = ISA_SEA_LEVEL_PRESSURE_PA) -> float:
    """Static pressure, Pa, at pressure altitude ``altitude_m`` (m, troposphere: below 11 km)."""
    return sea_level_pa * (1.0 - altitude_m / _H_SCALE) ** _EXPONENT


def altitude_from_pressure(pressure_pa: float, sea_level_pa: float = ISA_SEA_LEVEL_PRESSURE_PA) -> float:
    """Pressure altitude, m, of static pressure ``pressure_pa`` (Pa, > 0); NaN for a pressure that is not a positive number."""
    if not pressure_pa > 0.0:  # NaN and non-positive pressures alike
        return math.nan
    return _H_SCALE * (1.0 - (pressure_pa / sea_level_pa) ** (1.0 / _EXPONENT))


def pressure_per_metre(altitude_m: float, sea_level_pa: float = ISA_SEA_LEVEL_PRESSURE_PA) -> float:
    """``-dp/dh``, Pa per metre, at ``altitude_m``: converts an altitude std into a pressure std (12.0 Pa/m at sea level)."""
    return pressure_from_altitude(altitude_m, sea_level_pa) * _EXPONENT / (_H_SCALE - altitude_m)
