"""A steady horizontal wind, uniform or with a profile in height (the scenario's ``[wind]``).

The direction is meteorological, the one the wind blows *from* (clockwise from north): a wind
from 270 deg blows toward the east, ``w = -V (sin(from), cos(from), 0)`` in ENU. The speed is
``speed_mps`` at ``reference_height_m`` and follows, with the height ``h`` above ground, a

* ``uniform`` profile: the same at every height;
* ``power`` law, ``V(h) = V_ref (h / h_ref)^p`` (Hellmann; ``p`` = 1/7 over open terrain in
  neutral air, up to 0.3-0.4 in stable air);
* ``log`` law, ``V(h) = V_ref ln(h / z0) / ln(h_ref / z0)`` (the neutral surface layer, ``z0``
  the roughness length: 0.03 m open flat terrain, 0.1-0.25 m farmland, after the Davenport
  classification as in WMO-No. 8, Annex 1.B).

Every plant takes the wind at the scenario's height ``z`` of each aircraft (the scenario's
altitudes are heights above the ground, as in its Table 3): the ideal model as a wind that
carries the vehicles, the point mass and JSBSim through the air-relative velocity (JSBSim's
``atmosphere/wind-*``, set each control period when the profile is not uniform).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PROFILES = ("uniform", "power", "log")
MIN_HEIGHT_M = 0.1  # heights below this take the wind of this height (the profiles' floor)


@dataclass(frozen=True)
class SteadyWind:
    """A steady horizontal wind (see the module docstring).

    Attributes
    ----------
    speed_mps : float
        Wind speed at ``reference_height_m``.
    from_deg : float
        Direction it blows from, clockwise from north (meteorological).
    profile : {"uniform", "power", "log"}
        How the speed changes with height.
    reference_height_m : float
        Height of ``speed_mps`` (above ground).
    exponent : float
        Power-law exponent ``p``.
    roughness_m : float
        Log-law roughness length ``z0``.
    """

    speed_mps: float = 0.0
    from_deg: float = 270.0
    profile: str = "uniform"
    reference_height_m: float = 10.0
    exponent: float = 1.0 / 7.0
    roughness_m: float = 0.03

    @property
    def calm(self) -> bool:
        """Whether there is no wind."""
        return self.speed_mps == 0.0

    @property
    def uniform(self) -> bool:
        """Whether the wind is the same at every height."""
        return self.calm or self.profile == "uniform"

    def direction_enu(self) -> np.ndarray:
        """``(3,)`` unit vector the air moves along (ENU)."""
        a = math.radians(self.from_deg)
        return np.array([-math.sin(a), -math.cos(a), 0.0])

    def speed_at(self, h_m):
        """Wind speed (m/s) at heights ``h_m`` above ground (array or scalar)."""
        h = np.maximum(np.asarray(h_m, float), MIN_HEIGHT_M)
        if self.profile == "power":
            return self.speed_mps * (h / self.reference_height_m) ** self.exponent
        if self.profile == "log":
            z0 = self.roughness_m
            factor = np.log(np.maximum(h, z0) / z0) / math.log(self.reference_height_m / z0)
            return self.speed_mps * factor
        return self.speed_mps * np.ones_like(h)

    def at(self, h_m) -> np.ndarray:
        """Wind vectors ``(..., 3)`` (ENU, m/s, where the air moves to) at heights ``h_m``."""
        return np.multiply.outer(self.speed_at(h_m), self.direction_enu())
