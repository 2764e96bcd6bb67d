"""The ISA troposphere, as JSBSim's standard atmosphere computes it, and airspeed conversions.

The U.S. Standard Atmosphere 1976 (identical to the ICAO standard atmosphere, Doc 7488, below
32 km): in the troposphere the temperature falls linearly with the *geopotential* height
``H = r0 h / (r0 + h)`` (``h`` geometric), ``T = T0 - L H``, the pressure follows the
hydrostatic law ``p = p0 (T / T0)^(g0 / (R L))`` and ``rho = p / (R T)``. JSBSim's
``FGStandardAtmosphere`` does the same (a test holds the density against JSBSim's
``atmosphere/rho-slugs_ft3`` at several heights).

Speed limits are stated as calibrated airspeed, as flight manuals state them. Below Mach 0.3
calibrated and equivalent airspeed differ by less than 0.1 % (JSBSim at 45 m/s true at 3000 m:
CAS 38.78, EAS 38.77 m/s), so the point mass uses ``EAS = TAS sqrt(rho / rho0)`` for both.
"""

from __future__ import annotations

import numpy as np

# U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562), Table 1 and Eq. 18, 23, 33.
T0_K = 288.15
P0_PA = 101325.0
LAPSE_K_PER_M = 0.0065
R_J_PER_KG_K = 287.05287  # R* / M0 = 8314.32 / 28.9644
G0_MPS2 = 9.80665
R0_M = 6356766.0  # effective Earth radius of the geopotential height (JSBSim: 20855531.5 ft)
RHO0_KGPM3 = P0_PA / (R_J_PER_KG_K * T0_K)  # 1.2250 kg/m^3
TROPOPAUSE_M = 11_000.0  # geopotential


def isa_density_kgpm3(h_m):
    """ISA density (kg/m^3) at geometric height ``h_m`` (m above sea level, troposphere)."""
    h = np.minimum(np.asarray(h_m, float), 20_000.0)
    geopotential = np.minimum(R0_M * h / (R0_M + h), TROPOPAUSE_M)
    t = T0_K - LAPSE_K_PER_M * geopotential
    p = P0_PA * (t / T0_K) ** (G0_MPS2 / (R_J_PER_KG_K * LAPSE_K_PER_M))
    return p / (R_J_PER_KG_K * t)


def density_ratio(h_m):
    """``sigma = rho / rho0`` of the ISA at ``h_m``."""
    return isa_density_kgpm3(h_m) / RHO0_KGPM3


def eas_mps(tas_mps, h_m):
    """Equivalent airspeed ``TAS sqrt(sigma)`` (m/s), taken as calibrated below Mach 0.3."""
    return np.asarray(tas_mps, float) * np.sqrt(density_ratio(h_m))


def tas_mps(eas: float, h_m: float) -> float:
    """True airspeed (m/s) of an equivalent (calibrated) airspeed at ``h_m``."""
    return float(eas / np.sqrt(density_ratio(h_m)))
