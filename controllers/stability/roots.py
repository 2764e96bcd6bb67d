r"""Rightmost roots of the delay system of Eq. 13.

A Chebyshev collocation of its infinitesimal generator (Breda, Maset & Vermiglio, SIAM J. Sci.
Comput. 27 (2005) 482-495).
"""

from __future__ import annotations

import numpy as np
from wingman.controllers.stability.loop import ClosedLoop
from wingman.controllers.stability.modal import DelaySystem


def chebyshev_differentiation(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev points ``x_j = cos(pi j / n)`` on [-1, 1] and their differentiation matrix."""
    j = np.arange(degree + 1)
    x = np.cos(np.pi * j / degree)
    c = np.where((j == 0) | (j == degree), 2.0, 1.0) * (-1.0) ** j
    dx = x[:, None] - x[None, :]
    d = np.outer(c, 1.0 / c) / (dx + np.eye(degree + 1))
    return x, d - np.diag(d.sum(axis=1))


def delay_system_roots(
    a0: np.ndarray, a1: np.ndarray, tau_s: float, degree: int = 32
) -> np.ndarray:
    """Approximate characteristic roots of ``x' = A0 x + A1 x(t - tau)`` (spectral collocation).

    The infinitesimal generator of the delay equation is collocated on ``degree + 1`` Chebyshev
    points of ``[-tau, 0]``; its eigenvalues converge to the rightmost roots.

    Parameters
    ----------
    a0, a1 : numpy.ndarray
        ``(d, d)`` undelayed and delayed system matrices.
    tau_s : float
        Delay in s (0 gives the eigenvalues of ``A0 + A1``).
    degree : int, optional
        Chebyshev degree.

    Returns
    -------
    numpy.ndarray
        Eigenvalues of the collocated generator, complex.
    """
    if tau_s == 0:
        return np.linalg.eigvals(a0 + a1)
    dim = a0.shape[0]
    _, d = chebyshev_differentiation(degree)
    gen = np.kron(d * (2.0 / tau_s), np.eye(dim))
    gen[:dim, :] = 0.0
    gen[:dim, :dim] = a0
    gen[:dim, -dim:] = a1
    return np.linalg.eigvals(gen)


def spectral_abscissa(loop: ClosedLoop, tau_s: float, degree: int = 32) -> float:
    """Rightmost real part of the characteristic roots of Eq. 13 at delay ``tau_s`` (1/s).

    Uses the loop's ``M`` and ``N``, so the inner-loop lag is included when ``loop.lag_s > 0``.
    The roots are those of the blocks of :meth:`DelaySystem.from_loop` (per mode of Pi, or per
    diagonal block of its Schur form): exact, where the roots of a defective Pi's whole system
    are not (a Jordan chain of length ``N`` moves them by ``eps^(1/N)``: +0.004 1/s at the
    certified delay of a 16-follower chain, whose true abscissa there is negative).
    """
    blocks = {(m.tobytes(), n.tobytes()): (m, n) for m, n in DelaySystem.from_loop(loop).blocks}
    return max(
        float(delay_system_roots(m, -n, tau_s, degree).real.max()) for m, n in blocks.values()
    )
