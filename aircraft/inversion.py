"""Appendix A inversion: Earth-frame acceleration command -> thrust, lift and bank.

Appendix A (Eq. A1-A4) gives ``p'' = Xi [(T - D)/m, L sin(mu)/m, L cos(mu)/m]^T - g e_z`` in
ENU with the path-frame matrix (columns: along track, left of track, up normal to the path)

``Xi = [[cos g cos c, -sin c, -sin g cos c], [cos g sin c, cos c, -sin g sin c],
[sin g, 0, cos g]]``

for flight-path angle ``g = gamma`` and azimuth ``c = chi = atan2(v_north, v_east)``. Xi is a
rotation, so the inversion is ``[a_t, a_l, a_n] = Xi^T (u + g e_z)``: along-track specific
force ``(T - D)/m``, lift components to the left and up. The bank that turns the lift to the left
is negative in the aircraft convention (right wing down positive), so ``phi = -mu``.
"""

from __future__ import annotations

import math

import numpy as np

G_MPS2 = 9.80665


def path_matrix(v_enu_mps) -> tuple[tuple[float, float, float], ...]:
    """``Xi`` of Eq. A3 from the inertial velocity (ENU); columns along, left, up-normal.

    Plain tuples (row-major): it runs for every aircraft at every control step.
    """
    ve, vn, vu = v_enu_mps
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
    u_enu_mps2: np.ndarray, v_enu_mps: np.ndarray, g_mps2: float = G_MPS2
) -> tuple[float, float, float]:
    """Invert Eq. A3: acceleration command to ``(a_t, n, phi)``.

    Parameters
    ----------
    u_enu_mps2 : numpy.ndarray
        Commanded inertial acceleration ``u_i`` (ENU, m/s^2).
    v_enu_mps : numpy.ndarray
        Current inertial velocity (ENU, m/s), which sets ``gamma`` and ``chi``.
    g_mps2 : float, optional
        Gravity.

    Returns
    -------
    a_t_mps2 : float
        Along-track specific force ``(T - D)/m``.
    load_factor : float
        ``L / (m g)``.
    bank_rad : float
        Bank angle, right wing down positive (``-mu``).
    """
    ux, uy, uz = u_enu_mps2
    a_t, a_l, a_n = to_path(path_matrix(v_enu_mps), (ux, uy, uz + g_mps2))
    return float(a_t), math.hypot(a_l, a_n) / g_mps2, math.atan2(-a_l, a_n)


def forward(
    a_t_mps2: float,
    load_factor: float,
    bank_rad: float,
    v_enu_mps: np.ndarray,
    g_mps2: float = G_MPS2,
) -> np.ndarray:
    """Eq. A3 forward: ``(a_t, n, phi)`` and the velocity to the inertial acceleration (ENU)."""
    lift = load_factor * g_mps2
    w = np.array([a_t_mps2, -lift * math.sin(bank_rad), lift * math.cos(bank_rad)])
    return np.array(path_matrix(v_enu_mps)) @ w - np.array([0.0, 0.0, g_mps2])
