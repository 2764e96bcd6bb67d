"""WGS84 geodetic <-> local ENU (x east, y north, z up) frames used to place and read aircraft.

The ENU origin is a geodetic point; ``z`` is the ENU up coordinate, which over the few km of a
formation differs from the altitude above the ellipsoid by the Earth's curvature only
(about 0.08 m at 1 km).
"""

from __future__ import annotations

import math

import numpy as np

WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)


def geodetic_to_ecef(lat_rad: float, lon_rad: float, h_m: float) -> np.ndarray:
    """ECEF position (m) of a geodetic point on WGS84."""
    s, c = math.sin(lat_rad), math.cos(lat_rad)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)
    return np.array(
        [
            (n + h_m) * c * math.cos(lon_rad),
            (n + h_m) * c * math.sin(lon_rad),
            (n * (1.0 - WGS84_E2) + h_m) * s,
        ]
    )


def ecef_to_geodetic(xyz_m: np.ndarray) -> tuple[float, float, float]:
    """Geodetic latitude, longitude (rad) and height (m) of an ECEF point (Bowring, iterated)."""
    x, y, z = (float(v) for v in xyz_m)
    lon = math.atan2(y, x)
    r = math.hypot(x, y)
    lat = math.atan2(z, r * (1.0 - WGS84_E2))
    for _ in range(6):
        s = math.sin(lat)
        n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)
        h = r / math.cos(lat) - n
        lat = math.atan2(z, r * (1.0 - WGS84_E2 * n / (n + h)))
    s = math.sin(lat)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)
    return lat, lon, r / math.cos(lat) - n


class EnuFrame:
    """Local ENU frame at a geodetic origin.

    Parameters
    ----------
    lat0_rad, lon0_rad, h0_m : float
        Geodetic origin (WGS84); ``h0_m`` is the ellipsoid height of ENU ``z = 0``.
    """

    def __init__(self, lat0_rad: float, lon0_rad: float, h0_m: float) -> None:
        self.origin_ecef = tuple(float(v) for v in geodetic_to_ecef(lat0_rad, lon0_rad, h0_m))
        sl, cl = math.sin(lat0_rad), math.cos(lat0_rad)
        so, co = math.sin(lon0_rad), math.cos(lon0_rad)
        # rows: east, north, up unit vectors in ECEF
        self.rotation = ((-so, co, 0.0), (-sl * co, -sl * so, cl), (cl * co, cl * so, sl))

    def from_geodetic(
        self, lat_rad: float, lon_rad: float, h_m: float
    ) -> tuple[float, float, float]:
        """ENU position (m) of a geodetic point (scalar math: it runs every control step)."""
        s, c = math.sin(lat_rad), math.cos(lat_rad)
        n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)
        o = self.origin_ecef
        dx = (n + h_m) * c * math.cos(lon_rad) - o[0]
        dy = (n + h_m) * c * math.sin(lon_rad) - o[1]
        dz = (n * (1.0 - WGS84_E2) + h_m) * s - o[2]
        r = self.rotation
        return (
            r[0][0] * dx + r[0][1] * dy,
            r[1][0] * dx + r[1][1] * dy + r[1][2] * dz,
            r[2][0] * dx + r[2][1] * dy + r[2][2] * dz,
        )

    def to_geodetic(self, enu_m: np.ndarray) -> tuple[float, float, float]:
        """Geodetic latitude, longitude (rad) and height (m) of an ENU position."""
        rot = np.array(self.rotation)
        return ecef_to_geodetic(np.array(self.origin_ecef) + rot.T @ np.asarray(enu_m, float))
