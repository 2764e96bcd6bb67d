r"""Exact delay margin of Eq. 13, mode by mode of Pi.

Exact delay margin
------------------
Pi is block-triangularisable, so the characteristic function factors over its eigenvalues
``lambda``: ``s^2 (T s + 1) + lambda (f_v s + f_p) e^{-s tau} = 0`` (``T = 0`` without lag). On
``s = +-j w`` the moduli give ``T^2 W^3 + W^2 - |lambda|^2 f_v^2 W - |lambda|^2 f_p^2 = 0`` in
``W = w^2`` (one sign change: exactly one positive root ``w_c^2``; for ``T = 0`` the quadratic
``w^4 = |lambda|^2 (f_p^2 + f_v^2 w^2)``), and the phase condition gives
``w_c tau = arg(+-lambda) + atan2(f_v w_c, f_p) - atan(T w_c)`` modulo ``2 pi``. The smallest such
``tau`` over the modes (and both signs of ``w``) is the exact margin, valid when the delay-free
loop is stable (roots of ``T s^3 + s^2 + lambda f_v s + lambda f_p``; otherwise the margin is 0).
It is confirmed by the rightmost root of a Chebyshev collocation of the delay system's
infinitesimal generator (Breda, Maset & Vermiglio, SIAM J. Sci. Comput. 27 (2005) 482-495).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from wingman.controllers.stability.loop import ClosedLoop


@dataclass(frozen=True)
class ModeMargin:
    """Exact delay margin of one mode ``s^2 (T s + 1) + lambda (f_v s + f_p) e^{-s tau} = 0``."""

    eigenvalue: complex
    delay_margin_s: float
    crossing_frequency_rad_s: float
    stable_without_delay: bool


def _positive_cubic_root(c3: float, c2: float, c1: float, c0: float) -> float:
    """The one positive root of ``c3 W^3 + c2 W^2 + c1 W + c0`` (``c3, c2 > 0 >= c1, c0``)."""

    def poly(w: float) -> float:
        return ((c3 * w + c2) * w + c1) * w + c0

    hi = 1.0
    while poly(hi) < 0:
        hi *= 2.0
    return float(brentq(poly, 0.0, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps))


def mode_margin(
    eigenvalue: complex, position_gain: float, velocity_gain: float, lag_s: float = 0.0
) -> ModeMargin:
    """Exact delay margin of one mode of Pi (see the module docstring).

    Parameters
    ----------
    eigenvalue : complex
        Eigenvalue ``lambda`` of Pi.
    position_gain, velocity_gain : float
        ``f_p``, ``f_v``.
    lag_s : float, optional
        Inner-loop lag ``T`` in s (0: the double integrator of Eq. 1).

    Returns
    -------
    ModeMargin
        Margin 0 (and crossing frequency 0) if the delay-free mode is unstable.
    """
    lam = complex(eigenvalue)
    fp, fv, lag = position_gain, velocity_gain, lag_s
    if lag == 0:
        delay_free_roots = np.roots([1.0, lam * fv, lam * fp])
    else:
        delay_free_roots = np.roots([lag, 1.0, lam * fv, lam * fp])
    stable = bool(np.all(delay_free_roots.real < 0))
    if not stable:
        return ModeMargin(lam, 0.0, 0.0, False)
    mag2 = abs(lam) ** 2
    if lag == 0:
        w2 = 0.5 * (mag2 * fv**2 + np.sqrt(mag2**2 * fv**4 + 4 * mag2 * fp**2))
    else:
        w2 = _positive_cubic_root(lag**2, 1.0, -mag2 * fv**2, -mag2 * fp**2)
    w = float(np.sqrt(w2))
    lead = np.arctan2(fv * w, fp) - np.arctan(lag * w)
    taus = [np.mod(sign * np.angle(lam) + lead, 2 * np.pi) / w for sign in (1.0, -1.0)]
    return ModeMargin(lam, float(min(taus)), w, True)


def exact_delay_margin(loop: ClosedLoop) -> tuple[float, float, list[ModeMargin]]:
    """Smallest delay at which a characteristic root of Eq. 13 reaches the imaginary axis.

    Parameters
    ----------
    loop : ClosedLoop
        The per-axis closed loop (with its inner-loop lag, if any).

    Returns
    -------
    margin_s : float
        Exact delay margin in s (0 if the delay-free loop is unstable).
    crossing_frequency_rad_s : float
        Frequency of the crossing root at the margin.
    modes : list of ModeMargin
        One entry per eigenvalue of Pi.
    """
    modes = [
        mode_margin(lam, loop.position_gain, loop.velocity_gain, loop.lag_s)
        for lam in np.linalg.eigvals(loop.pi)
    ]
    worst = min(modes, key=lambda m: m.delay_margin_s)
    return worst.delay_margin_s, worst.crossing_frequency_rad_s, modes
