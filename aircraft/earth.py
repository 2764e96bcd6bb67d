"""The rotating Earth as JSBSim integrates it: apparent gravity at a position and velocity.

JSBSim integrates the equations of motion in an inertial frame around a rotating WGS84 Earth.
Relative to the Earth (the frame of the formation's ENU coordinates) a body on which only
gravity acts accelerates with the *apparent gravity*

``g_app = G(r) - Omega x (Omega x r) - 2 Omega x v``,

gravitation (JSBSim's J2 model, ``FGInertial::GetGravityJ2``, Stevens and Lewis Eq. 1.4-16),
the centrifugal term of the Earth's rotation and the Coriolis term of the velocity ``v``
relative to the Earth. Appendix A writes ``p'' = Xi [(T - D)/m, L sin mu / m, L cos mu / m] -
g e_z`` with a constant ``g``; here ``- g e_z`` becomes ``g_app``, so that the acceleration the
inversion commands is the one JSBSim integrates: level flight needs the specific force
``-g_app`` (a test holds this against JSBSim's trimmed specific force), 9.7945 m/s^2 up flying
east at 45 m/s at 47 deg N and 3000 m, 9.8034 flying west (the Eotvos effect, ``2 Omega cos(lat)
V``), where JSBSim's gravitation alone is 9.8146. The horizontal Coriolis term, ``2 Omega
sin(lat) V`` = 4.8 mm/s^2 to the right of the track, is part of ``g_app`` too.

:class:`ApparentGravity` is ``g_app`` near a reference point, the form every plant evaluates
each control period: its value there without the Coriolis term (``static``), the gravitation's
magnitude there, and the Earth's rate in the local ENU axes; the Coriolis term is added for the
velocity of the moment and the change of gravitation with height from JSBSim's own gravity
(or, on the point mass, from the inverse-square law).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from wingman.aircraft.frames import WGS84_A_M, geodetic_to_ecef

# JSBSim FGInertial (src/models/FGInertial.cpp), WGS84 values: GM = 14.0764417572e15 ft^3/s^2,
# J2 = 1.08262982e-3, semimajor axis 20925646.32546 ft, rotation rate 7.292115e-5 rad/s.
GM_M3_S2 = 14.0764417572e15 * 0.3048**3  # = 3.986004418e14 m^3/s^2 (WGS84)
J2 = 1.08262982e-3
OMEGA_EARTH_RAD_S = 0.00007292115
# Standard gravity (3rd CGPM, 1901): the unit of JSBSim's load factors Nx, Ny, Nz and of every
# load factor here (``n = |lift specific force| / G0``).
G0_MPS2 = 9.80665


def gravitation_ecef(r_ecef_m: np.ndarray) -> np.ndarray:
    """WGS84 J2 gravitation (m/s^2, ECEF) at an ECEF position, as ``FGInertial::GetGravityJ2``.

    The latitude in the J2 term is geocentric (``z / r``), as in JSBSim.
    """
    x, y, z = (float(c) for c in r_ecef_m)
    r = math.sqrt(x * x + y * y + z * z)
    sin_lat = z / r
    pre = 1.5 * J2 * (WGS84_A_M / r) ** 2
    xy = 1.0 - 5.0 * sin_lat * sin_lat
    zz = 3.0 - 5.0 * sin_lat * sin_lat
    g = GM_M3_S2 / (r * r)
    return np.array(
        [-g * (1 + pre * xy) * x / r, -g * (1 + pre * xy) * y / r, -g * (1 + pre * zz) * z / r]
    )


def enu_rotation(lat_rad: float, lon_rad: float) -> np.ndarray:
    """``(3, 3)`` rows: the east, north and up unit vectors of a geodetic point, in ECEF."""
    sl, cl, so, co = math.sin(lat_rad), math.cos(lat_rad), math.sin(lon_rad), math.cos(lon_rad)
    return np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])


def earth_rate_enu(lat_rad: float) -> tuple[float, float, float]:
    """The Earth's rotation in local ENU axes (rad/s): ``(0, Omega cos lat, Omega sin lat)``."""
    return (0.0, OMEGA_EARTH_RAD_S * math.cos(lat_rad), OMEGA_EARTH_RAD_S * math.sin(lat_rad))


def coriolis_enu(omega_enu_rad_s, v_enu_mps) -> tuple[float, float, float]:
    """``-2 Omega x v`` (m/s^2, ENU) for a velocity relative to the Earth."""
    _, on, ou = omega_enu_rad_s
    ve, vn, vu = v_enu_mps
    return (-2.0 * (on * vu - ou * vn), -2.0 * ou * ve, 2.0 * on * ve)


def apparent_gravity_enu(lat_rad: float, lon_rad: float, h_m: float, v_enu_mps) -> np.ndarray:
    """``g_app = G - Omega x (Omega x r) - 2 Omega x v`` (m/s^2) in the local ENU axes.

    Parameters
    ----------
    lat_rad, lon_rad, h_m : float
        Geodetic position (WGS84).
    v_enu_mps : sequence of float
        Velocity relative to the Earth, local ENU (JSBSim's ``velocities/v-*-fps``).

    Returns
    -------
    numpy.ndarray
        ``(3,)`` east, north, up (the up component is about -9.8).
    """
    r = geodetic_to_ecef(lat_rad, lon_rad, h_m)
    rot = enu_rotation(lat_rad, lon_rad)
    omega = np.array([0.0, 0.0, OMEGA_EARTH_RAD_S])
    g = gravitation_ecef(r) - np.cross(omega, np.cross(omega, r))
    return rot @ g + np.array(coriolis_enu(earth_rate_enu(lat_rad), v_enu_mps))


@dataclass(frozen=True)
class ApparentGravity:
    """``g_app`` near a reference point, as the inversion evaluates it every control period.

    ``at(v, gravitation)`` is ``static + (0, 0, -(gravitation - gravitation_ref)) - 2 Omega x v``:
    gravitation and centrifugal term at the reference point, the gravitation's change with
    height since (JSBSim's ``accelerations/gravity-ft_sec2`` now, or :meth:`gravitation_at`),
    and the Coriolis term of the velocity. Over a formation (a few km) the latitude, and so the
    centrifugal term and ``Omega``'s local axes, change by less than 1e-5 of ``g``.

    Attributes
    ----------
    static_enu_mps2 : tuple of float
        ``G - Omega x (Omega x r)`` at the reference point (ENU, m/s^2).
    gravitation_mps2 : float
        ``|G|`` there (JSBSim's ``accelerations/gravity-ft_sec2``).
    omega_enu_rad_s : tuple of float
        The Earth's rate in the local ENU axes.
    radius_m : float
        Distance of the reference point from the Earth's centre (inverse-square law).
    """

    static_enu_mps2: tuple[float, float, float]
    gravitation_mps2: float
    omega_enu_rad_s: tuple[float, float, float]
    radius_m: float

    @classmethod
    def at_point(cls, lat_rad: float, lon_rad: float, h_m: float) -> ApparentGravity:
        """The apparent gravity near a geodetic point (WGS84)."""
        r = geodetic_to_ecef(lat_rad, lon_rad, h_m)
        static = apparent_gravity_enu(lat_rad, lon_rad, h_m, (0.0, 0.0, 0.0))
        return cls(
            tuple(float(c) for c in static),
            float(np.linalg.norm(gravitation_ecef(r))),
            earth_rate_enu(lat_rad),
            float(np.linalg.norm(r)),
        )

    @property
    def up_mps2(self) -> float:
        """Magnitude of the vertical static part, ``-static[2]`` (about 9.80 m/s^2)."""
        return -self.static_enu_mps2[2]

    def gravitation_at(self, dh_m):
        """``|G|`` at ``dh_m`` above the reference point (inverse-square law)."""
        return self.gravitation_mps2 * (self.radius_m / (self.radius_m + dh_m)) ** 2

    def at(self, v_enu_mps, gravitation_mps2: float | None = None) -> tuple[float, float, float]:
        """``g_app`` (ENU, m/s^2) for a velocity, and the gravitation's magnitude now if given.

        ``v_enu_mps`` may hold three arrays (east, north, up) of the same shape: the result is
        three arrays, each sample's value as for that velocity alone.
        """
        ce, cn, cu = coriolis_enu(self.omega_enu_rad_s, v_enu_mps)
        ge, gn, gu = self.static_enu_mps2
        dg = 0.0 if gravitation_mps2 is None else gravitation_mps2 - self.gravitation_mps2
        return ge + ce, gn + cn, gu - dg + cu
