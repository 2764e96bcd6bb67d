r"""Stability of the delayed loop of Eq. 13: LMI (Eq. 25), norm bound (Eq. 26-27), exact margin.

Closed loop
-----------
With an exact observer (``e = 0``, Sec. 4.1) Eq. 11 gives Eq. 13,
``rho' = M rho - N rho(t - tau)`` with ``M = I_N kron A`` and ``N = Pi kron B F``.
``A``, ``B`` and ``F = [f_p I3, f_v I3]`` act on each axis alike, so the loop is three copies of
the per-axis system with ``M = I_N kron A2`` and ``N = Pi kron (b2 f)``, ``f = [f_p, f_v]``:
everything here works on that ``2N``-dimensional system.

The LMI, derived for this system (Appendix D)
---------------------------------------------
The printed Eq. 25 lost its signs, and in the form ``Omega = P(M + N) + ...`` it can never be
feasible because ``M + N`` is unstable. Take the functional of Appendix D,
``V = V1 + V2 + V3``, ``V1 = rho^T P rho``, ``V2 = int_{t-tau}^t rho^T Q rho ds``,
``V3 = int_{-tau}^0 int_{t+theta}^t rho'^T R rho' ds dtheta`` with ``P, Q, R > 0``. Along
Eq. 13, with ``rho_tau = rho(t - tau)`` and ``xi = [rho; rho_tau]``,

* ``V1' = 2 rho^T P (M rho - N rho_tau)``,
* ``V2' = rho^T Q rho - rho_tau^T Q rho_tau``,
* ``V3' = tau rho'^T R rho' - int_{t-tau}^t rho'^T R rho' ds
  <= tau rho'^T R rho' - (rho - rho_tau)^T R (rho - rho_tau) / tau`` (Jensen's inequality),

and ``rho' = G xi`` with ``G = [M, -N]``. Hence ``V' <= xi^T (Phi0 + tau G^T R G) xi`` with

``Phi0 = [[P M + M^T P + Q - R/tau, -P N + R/tau], [*, -Q - R/tau]]``,

and by a Schur complement (Lemma 2) ``V' < 0`` for ``xi != 0`` whenever

``[[P M + M^T P + Q - R/tau, -P N + R/tau, M^T R],``
`` [*,                       -Q - R/tau,   -N^T R],``
`` [*,                       *,            -R/tau]] < 0``.

This is linear in ``(P, Q, R)`` for fixed ``tau``. It is solved as
``max t  s.t.  LMI <= -t I, P, Q, R >= t I, tr P + tr Q + tr R = 1`` (the condition is
homogeneous, so the trace fixes the scale and ``t`` measures strictness); ``tau`` is certified
when ``t > STRICTNESS`` and the returned matrices pass a numerical eigenvalue check. The largest
certified ``tau`` is bisected. As ``tau -> 0`` the condition needs ``M - N`` Hurwitz, i.e. a
stable delay-free loop.

Norm bound (Eq. 26-27)
----------------------
The paper bounds ``tau ||N||^2 lambda_max(R) < lambda_min(Q)``: by the Rayleigh quotient this
makes the block ``tau N^T R N - Q`` of its printed LMI negative. It is a sufficient condition for
that one block, given ``Q`` and ``R``; it is not by itself a stability guarantee.

Exact delay margin
------------------
Pi is block-triangularisable, so the characteristic function factors over its eigenvalues
``lambda``: ``s^2 + lambda (f_v s + f_p) e^{-s tau} = 0``. On ``s = +-j w``:
``w^4 = |lambda|^2 (f_p^2 + f_v^2 w^2)`` has one positive root ``w_c`` and the phase condition
gives ``w_c tau = arg(+-lambda) + atan2(f_v w_c, f_p)`` modulo ``2 pi``. The smallest such
``tau`` over the modes (and both signs of ``w``) is the exact margin, valid when the delay-free
loop is stable (otherwise the margin is 0). It is confirmed by the rightmost root of a
Chebyshev collocation of the delay system's infinitesimal generator.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from controllers.model import axis_matrices

STRICTNESS = 1e-7  # smallest margin t (trace-normalised) counted as strictly feasible
SOLVERS = ("CLARABEL", "SCS")


@dataclass(frozen=True)
class ClosedLoop:
    """Per-axis closed loop of Eq. 13, ``rho' = M rho - N rho(t - tau)``.

    Parameters
    ----------
    pi : numpy.ndarray
        ``(N, N)`` coupling matrix ``Pi`` of Appendix C.
    position_gain, velocity_gain : float
        ``f_p`` and ``f_v`` of ``F``.
    """

    pi: np.ndarray
    position_gain: float
    velocity_gain: float

    @property
    def m(self) -> np.ndarray:
        """``M = I_N kron A2`` (``2N x 2N``)."""
        a2, _ = axis_matrices()
        return np.kron(np.eye(self.pi.shape[0]), a2)

    @property
    def n(self) -> np.ndarray:
        """``N = Pi kron (b2 f)`` (``2N x 2N``)."""
        _, b2 = axis_matrices()
        return np.kron(self.pi, b2 @ np.array([[self.position_gain, self.velocity_gain]]))


@dataclass(frozen=True)
class ModeMargin:
    """Exact delay margin of one mode ``s^2 + lambda (f_v s + f_p) e^{-s tau} = 0``."""

    eigenvalue: complex
    delay_margin_s: float
    crossing_frequency_rad_s: float
    stable_without_delay: bool


def mode_margin(eigenvalue: complex, position_gain: float, velocity_gain: float) -> ModeMargin:
    """Exact delay margin of one mode of Pi (see the module docstring).

    Parameters
    ----------
    eigenvalue : complex
        Eigenvalue ``lambda`` of Pi.
    position_gain, velocity_gain : float
        ``f_p``, ``f_v``.

    Returns
    -------
    ModeMargin
        Margin 0 (and crossing frequency 0) if the delay-free mode is unstable.
    """
    lam = complex(eigenvalue)
    fp, fv = position_gain, velocity_gain
    delay_free_roots = np.roots([1.0, lam * fv, lam * fp])
    stable = bool(np.all(delay_free_roots.real < 0))
    if not stable:
        return ModeMargin(lam, 0.0, 0.0, False)
    mag2 = abs(lam) ** 2
    w2 = 0.5 * (mag2 * fv**2 + np.sqrt(mag2**2 * fv**4 + 4 * mag2 * fp**2))
    w = float(np.sqrt(w2))
    lead = np.arctan2(fv * w, fp)
    taus = [np.mod(sign * np.angle(lam) + lead, 2 * np.pi) / w for sign in (1.0, -1.0)]
    return ModeMargin(lam, float(min(taus)), w, True)


def exact_delay_margin(loop: ClosedLoop) -> tuple[float, float, list[ModeMargin]]:
    """Smallest delay at which a characteristic root of Eq. 13 reaches the imaginary axis.

    Parameters
    ----------
    loop : ClosedLoop
        The per-axis closed loop.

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
        mode_margin(lam, loop.position_gain, loop.velocity_gain)
        for lam in np.linalg.eigvals(loop.pi)
    ]
    worst = min(modes, key=lambda m: m.delay_margin_s)
    return worst.delay_margin_s, worst.crossing_frequency_rad_s, modes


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
    """Rightmost real part of the characteristic roots of Eq. 13 at delay ``tau_s`` (1/s)."""
    return float(delay_system_roots(loop.m, -loop.n, tau_s, degree).real.max())


@dataclass(frozen=True)
class LmiResult:
    """Outcome of one LMI solve at a fixed delay."""

    tau_s: float
    feasible: bool
    margin: float
    status: str
    solver: str
    solve_time_s: float
    p: np.ndarray | None = None
    q: np.ndarray | None = None
    r: np.ndarray | None = None


class DelayLmi:
    """The Lyapunov-Krasovskii LMI of this module's docstring for ``rho' = M rho - N rho_tau``.

    The problem is built once with ``1/tau`` as a parameter and re-solved per delay.

    Parameters
    ----------
    m, n : numpy.ndarray
        ``(d, d)`` matrices of Eq. 13.
    """

    def __init__(self, m: np.ndarray, n: np.ndarray) -> None:
        d = m.shape[0]
        self._p = cp.Variable((d, d), symmetric=True)
        self._q = cp.Variable((d, d), symmetric=True)
        self._r = cp.Variable((d, d), symmetric=True)
        self._inv_tau = cp.Parameter(nonneg=True)
        self._t = cp.Variable()
        p, q, r, it = self._p, self._q, self._r, self._inv_tau
        lmi = cp.bmat(
            [
                [p @ m + m.T @ p + q - it * r, -p @ n + it * r, m.T @ r],
                [(-p @ n + it * r).T, -q - it * r, -n.T @ r],
                [(m.T @ r).T, (-n.T @ r).T, -it * r],
            ]
        )
        self._lmi = lmi
        eye = np.eye(d)
        self._problem = cp.Problem(
            cp.Maximize(self._t),
            [
                0.5 * (lmi + lmi.T) << -self._t * np.eye(3 * d),
                p >> self._t * eye,
                q >> self._t * eye,
                r >> self._t * eye,
                cp.trace(p) + cp.trace(q) + cp.trace(r) == 1,
            ],
        )
        self._m, self._n = m, n

    def _check(self, tau_s: float, p: np.ndarray, q: np.ndarray, r: np.ndarray) -> bool:
        """Independent numpy check that the returned matrices certify ``tau_s``."""
        m, n = self._m, self._n
        it = 1.0 / tau_s
        lmi = np.block(
            [
                [p @ m + m.T @ p + q - it * r, -p @ n + it * r, m.T @ r],
                [(-p @ n + it * r).T, -q - it * r, -n.T @ r],
                [(m.T @ r).T, (-n.T @ r).T, -it * r],
            ]
        )
        neg = np.linalg.eigvalsh(0.5 * (lmi + lmi.T)).max() < 0
        pos = all(np.linalg.eigvalsh(x).min() > 0 for x in (p, q, r))
        return bool(neg and pos)

    def solve(self, tau_s: float) -> LmiResult:
        """Solve at delay ``tau_s`` with Clarabel, falling back to SCS when Clarabel fails."""
        self._inv_tau.value = 1.0 / tau_s
        status, solver, elapsed = "not solved", SOLVERS[0], 0.0
        for solver in SOLVERS:
            start = time.perf_counter()
            try:
                self._problem.solve(solver=solver)
                status = self._problem.status
            except cp.error.SolverError as exc:
                status = f"solver error: {exc}"
            elapsed += time.perf_counter() - start
            if status in (cp.OPTIMAL, cp.INFEASIBLE, cp.UNBOUNDED):
                break
        margin = float(self._t.value) if self._t.value is not None else float("-inf")
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or margin <= STRICTNESS:
            return LmiResult(tau_s, False, margin, status, solver, elapsed)
        p, q, r = (np.array(v.value) for v in (self._p, self._q, self._r))
        ok = self._check(tau_s, p, q, r)
        return LmiResult(tau_s, ok, margin, status, solver, elapsed, p, q, r)


def lmi_max_tau(
    loop: ClosedLoop, tau_hi_s: float, tol_s: float = 1e-3, tau_lo_s: float = 1e-3
) -> tuple[float, LmiResult | None, list[LmiResult]]:
    """Bisect the largest delay the LMI certifies, in ``[tau_lo_s, tau_hi_s]``.

    Parameters
    ----------
    loop : ClosedLoop
        The per-axis closed loop.
    tau_hi_s : float
        Upper end of the search (the exact margin: the LMI is only sufficient).
    tol_s : float, optional
        Bisection tolerance in s.
    tau_lo_s : float, optional
        Smallest delay tried; infeasible there means the LMI certifies nothing (returns 0).

    Returns
    -------
    tau_s : float
        Largest certified delay (0 if none).
    best : LmiResult or None
        The certificate at that delay.
    solves : list of LmiResult
        Every solve, in order.
    """
    lmi = DelayLmi(loop.m, loop.n)
    solves = [lmi.solve(tau_lo_s)]
    if not solves[0].feasible:
        return 0.0, None, solves
    lo, best, hi = tau_lo_s, solves[0], tau_hi_s
    top = lmi.solve(hi)
    solves.append(top)
    if top.feasible:
        return hi, top, solves
    while hi - lo > tol_s:
        mid = 0.5 * (lo + hi)
        res = lmi.solve(mid)
        solves.append(res)
        if res.feasible:
            lo, best = mid, res
        else:
            hi = mid
    return lo, best, solves


def norm_bound_max_tau(loop: ClosedLoop, q: np.ndarray, r: np.ndarray) -> float:
    """Largest ``tau`` allowed by Eq. 26-27, ``||N||^2 < lambda_min(Q) / (tau lambda_max(R))``.

    Sufficient only for the block ``tau N^T R N - Q < 0`` of the printed Eq. 25, given Q and R.

    Parameters
    ----------
    loop : ClosedLoop
        The per-axis closed loop (``||N|| = ||Pi|| ||B F||``).
    q, r : numpy.ndarray
        The Q and R matrices (e.g. of an LMI certificate).

    Returns
    -------
    float
        The bound in s.
    """
    n_norm = np.linalg.norm(loop.n, 2)
    return float(np.linalg.eigvalsh(q).min() / (np.linalg.eigvalsh(r).max() * n_norm**2))
