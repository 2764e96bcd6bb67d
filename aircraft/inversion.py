"""Appendix A inversion in true wind axes: Earth-frame acceleration command -> thrust, lift, bank.

Appendix A (Eq. A1-A4) writes the point mass as

``p'' = Xi [(T - D)/m, L sin(mu)/m, L cos(mu)/m]^T - g e_z``

in ENU with the path-frame matrix (columns: along track, left of track, up normal to the path)

``Xi = [[cos g cos c, -sin c, -sin g cos c], [cos g sin c, cos c, -sin g sin c],
[sin g, 0, cos g]]``.

Lift and drag act in the wind axes of the **air-relative** velocity ``v_a = v - w`` (``w`` the
wind at the aircraft: steady wind + gust + turbulence), and thrust along it (Appendix A's
small-angle assumption). So ``Xi`` is built here from ``v_a``: flight-path angle
``g = gamma_a = atan2(v_a,up, |v_a,horizontal|)`` and azimuth ``c = chi_a = atan2(v_a,north,
v_a,east)`` (from east, counter-clockwise, DESIGN's ENU convention). In calm air ``v_a = v`` and
this is the inertial path frame. The command ``u`` stays the inertial acceleration in ENU. Xi is
a rotation, so the inversion is ``[a_t, a_l, a_n] = Xi_a^T (u + g e_z)``: along-track specific
force ``(T - D)/m`` along ``v_a``, lift components to the left of ``v_a`` (horizontal) and up
normal to it. The bank that turns the lift to the left is negative in the aircraft convention
(right wing down positive), so ``phi = -mu``.

What is assumed when the wind changes. With the forces in the wind axes of ``v_a``, Eq. A3 is
Newton's second law for the *inertial* acceleration at each instant, whatever the wind does: the
decomposition of ``u`` is exact at the instant of the command. What a changing wind (gust,
turbulence) adds is in the air-path kinematics: ``v_a' = p'' - w'``, so Appendix A's equations in
``(V, gamma, chi)`` of ``v_a`` (``V' = a_t - g sin(gamma)``, ...) hold only for an air mass that
does not accelerate (``w' = 0``); in a gust the frame ``Xi_a`` turns, and the lift a given angle
of attack makes changes, with ``w'``. The inversion takes the frame of ``v_a`` measured when the
command is given and holds it over the control period (quasi-steady), with no feed-forward of
``w'`` (which the air data do not give): the change that ``w'`` makes to the airspeed and to the
angle of attack is left to the inner loops, which close on the measured airspeed, load factor
and specific force. In steady wind (``w' = 0``) the inversion and Appendix A agree exactly.

Gravity is the apparent gravity of the rotating Earth (:mod:`aircraft.earth`), the
vector ``g_app`` JSBSim integrates: Eq. A3's ``- g e_z`` is ``+ g_app`` here (``g_app = (0, 0, -g)``
is Appendix A's flat Earth), so ``[a_t, a_l, a_n] = Xi_a^T (u - g_app)``. The load factor is in
units of the standard gravity ``G0`` (JSBSim's ``Nz``, an accelerometer's): ``n = |(a_l, a_n)|
/ G0``.
"""

from __future__ import annotations

import math

import numpy as np
from wingman.aircraft.earth import G0_MPS2

G_MPS2 = G0_MPS2
FLAT_GRAVITY_ENU_MPS2 = (0.0, 0.0, -G0_MPS2)  # Appendix A's constant gravity, for tests


def air_velocity(v_enu_mps, wind_enu_mps) -> tuple[float, float, float]:
    """Air-relative velocity ``v_a = v - w`` (ENU, m/s) from the inertial velocity and the wind.

    Parameters
    ----------
    v_enu_mps : sequence of float
        Inertial velocity (ENU, m/s).
    wind_enu_mps : sequence of float
        Total wind at the aircraft (ENU, m/s): where the air moves to.

    Returns
    -------
    tuple of float
        ``v_a`` (ENU, m/s), whose wind axes carry lift and drag (Eq. A3).
    """
    return (
        v_enu_mps[0] - wind_enu_mps[0],
        v_enu_mps[1] - wind_enu_mps[1],
        v_enu_mps[2] - wind_enu_mps[2],
    )


def path_matrix(v_air_enu_mps) -> tuple[tuple[float, float, float], ...]:
    """``Xi`` of Eq. A3 from the air-relative velocity (ENU); columns along, left, up-normal.

    Parameters
    ----------
    v_air_enu_mps : sequence of float
        Air-relative velocity ``v_a = v - w`` (ENU, m/s); in calm air the inertial velocity.

    Returns
    -------
    tuple of tuple of float
        ``Xi_a`` row-major (plain tuples: it runs for every aircraft at every control step).
    """
    ve, vn, vu = v_air_enu_mps
    horizontal = math.hypot(ve, vn)
    speed = math.hypot(horizontal, vu)
    cg, sg = horizontal / speed, vu / speed
    cc, sc = (ve / horizontal, vn / horizontal) if horizontal > 0 else (1.0, 0.0)
    return ((cg * cc, -sc, -sg * cc), (cg * sc, cc, -sg * sc), (sg, 0.0, cg))


def to_path(xi, vector) -> tuple[float, float, float]:
    """Components ``Xi^T w`` of an ENU vector along track, left and up-normal."""
    x, y, z = vector
    return tuple(xi[0][j] * x + xi[1][j] * y + xi[2][j] * z for j in range(3))


def invert(
    u_enu_mps2, v_air_enu_mps, gravity_enu_mps2=FLAT_GRAVITY_ENU_MPS2
) -> tuple[float, float, float]:
    """Invert Eq. A3 in wind axes: inertial acceleration command to ``(a_t, n, phi)``.

    Parameters
    ----------
    u_enu_mps2 : sequence of float
        Commanded acceleration ``u_i`` relative to the Earth (ENU, m/s^2).
    v_air_enu_mps : sequence of float
        Air-relative velocity ``v_a = v - w`` (ENU, m/s, :func:`air_velocity`), which sets
        ``gamma_a`` and ``chi_a`` of ``Xi_a``; in calm air the inertial velocity.
    gravity_enu_mps2 : sequence of float, optional
        The apparent gravity ``g_app`` (ENU, m/s^2; :class:`aircraft.earth.ApparentGravity`);
        Appendix A's ``(0, 0, -G0)`` by default.

    Returns
    -------
    a_t_mps2 : float
        Specific force along ``v_a``, ``(T - D)/m``.
    load_factor : float
        ``L / (m G0)``.
    bank_rad : float
        Bank angle, right wing down positive (``-mu``).
    """
    ux, uy, uz = u_enu_mps2
    gx, gy, gz = gravity_enu_mps2
    a_t, a_l, a_n = to_path(path_matrix(v_air_enu_mps), (ux - gx, uy - gy, uz - gz))
    return float(a_t), math.hypot(a_l, a_n) / G0_MPS2, math.atan2(-a_l, a_n)


def forward(
    a_t_mps2: float,
    load_factor: float,
    bank_rad: float,
    v_air_enu_mps,
    gravity_enu_mps2=FLAT_GRAVITY_ENU_MPS2,
) -> np.ndarray:
    """Eq. A3 forward in wind axes: ``(a_t, n, phi)`` and ``v_a`` to the acceleration.

    Parameters
    ----------
    a_t_mps2, load_factor, bank_rad : float
        Specific force along ``v_a``, load factor (units of ``G0``) and bank (right wing down
        positive).
    v_air_enu_mps : sequence of float
        Air-relative velocity (ENU, m/s) whose wind axes carry the forces.
    gravity_enu_mps2 : sequence of float, optional
        The apparent gravity (ENU, m/s^2).

    Returns
    -------
    numpy.ndarray
        Acceleration ``p''`` relative to the Earth (ENU, m/s^2).
    """
    lift = load_factor * G0_MPS2
    w = np.array([a_t_mps2, -lift * math.sin(bank_rad), lift * math.cos(bank_rad)])
    return np.array(path_matrix(v_air_enu_mps)) @ w + np.asarray(gravity_enu_mps2, float)
