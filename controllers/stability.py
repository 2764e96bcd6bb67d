r"""Stability of the delayed loop of Eq. 13: LMIs (Eq. 25), norm bound (Eq. 26-27), exact margins.

Closed loop
-----------
With an exact observer (``e = 0``, Sec. 4.1) Eq. 11 gives Eq. 13,
``rho' = M rho - N rho(t - tau)`` with ``M = I_N kron A`` and ``N = Pi kron B F``.
``A``, ``B`` and ``F = [f_p I3, f_v I3]`` act on each axis alike, so the loop is three copies of
the per-axis system with ``M = I_N kron A2`` and ``N = Pi kron (b2 f)``, ``f = [f_p, f_v]``:
everything here works on that ``2N``-dimensional system.

With a first-order inner-loop lag ``T`` (``lag_s``, the fidelity ladder's third rung) each
follower's acceleration follows the command through ``a' = (u - a) / T``. Per axis the state is
``[p, v, a]``, ``A3 = [[0, 1, 0], [0, 0, 1], [0, 0, -1/T]]``, ``b3 = [0, 0, 1/T]^T``,
``f3 = [f_p, f_v, 0]``, and ``M = I_N kron A3``, ``N = Pi kron (b3 f3)`` (``3N``-dimensional).
Every routine below takes the lag from :class:`ClosedLoop`.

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

Wirtinger and Bessel-Legendre LMIs (constant delay)
---------------------------------------------------
Jensen's inequality keeps only the mean of ``rho'`` over ``[t - tau, t]``. The Bessel-Legendre
inequality (Seuret & Gouaisbaut, Syst. Control Lett. 81 (2015) 1-7, Lemma 3) keeps its
projections on the shifted Legendre polynomials ``L_k(u)`` of ``u = (s - t + tau) / tau`` in
``[0, 1]`` (``L_0 = 1``, ``L_1 = 2u - 1``, ``L_2 = 6u^2 - 6u + 1``):
``tau int_{t-tau}^t rho'^T R rho' ds >= sum_{k=0}^{K} (2k + 1) Omega_k^T R Omega_k``, where
integrating by parts, with ``nu_j = int_0^1 L_j(u) rho(t - tau + tau u) du`` and
``L_k' = 2 sum_{j = k-1, k-3, ...} (2j + 1) L_j``,

``Omega_k = rho - (-1)^k rho_tau - sum_{j<k} c_kj nu_j``, ``c_kj = 2 (2j + 1)`` for odd ``k - j``

(``Omega_0 = rho - rho_tau``: Jensen; ``Omega_1 = rho + rho_tau - 2 nu_0``: the Wirtinger-based
inequality of Seuret & Gouaisbaut, Automatica 49 (2013) 2860-2866, Corollary 4). The functional
of order ``K`` (ibid., Theorem 5 for ``K = 1``; SCL 2015, Theorem 3) is
``V = eta^T P eta + int_{t-tau}^t rho^T S rho ds + tau int_{-tau}^0 int_{t+theta}^t rho'^T R rho'``
with ``eta = [rho; nu_0; ...; nu_{K-1}]``. Since ``tau nu_j' = Omega_j``, with
``xi = [rho; rho_tau; nu_0; ...; nu_{K-1}]``, ``rho' = A_c xi``, ``A_c = [M, -N, 0, ...]``,

``V' <= xi^T [He(Pi1^T P Pi2a) + (1/tau) He(Pi1^T P Pi2b) + e0^T S e0 - e1^T S e1
- sum_k (2k + 1) Omega_k^T R Omega_k + tau^2 A_c^T R A_c] xi``,

``Pi1 xi = eta``, ``Pi2a xi = [rho'; 0]``, ``Pi2b xi = [0; Omega_0; ...; Omega_{K-1}]``. The
bracket is affine in the two parameters ``1/tau`` and ``tau^2``, so one cvxpy problem serves
every delay. ``K = 0`` is the Jensen LMI above (without the Schur complement), ``K = 1`` the
Wirtinger one, ``K = 2`` the second-order Bessel-Legendre one. Published benchmark (Seuret &
Gouaisbaut 2013, Example 1): ``A = [[-2, 0], [0, -0.9]]``, ``A_d = [[-1, 0], [-1, -1]]``:
Jensen 4.472, Wirtinger 6.059, exact 6.1725.

Interval time-varying delay with no bound on its rate
-----------------------------------------------------
For ``rho' = M rho - N rho(t - tau(t))``, ``h1 <= tau(t) <= h2``, ``tau`` only measurable (the
paper's delay jumps every 0.5 s), take (Park, Ko & Jeong, Automatica 47 (2011) 235-238,
Sec. 3; the Wirtinger form as in Seuret & Gouaisbaut 2013, Sec. 5)

``V = rho^T P rho + int_{t-h1}^t rho^T Q1 rho + int_{t-h2}^{t-h1} rho^T Q2 rho
+ h1 int_{-h1}^0 int_{t+theta}^t rho'^T R1 rho'
+ h12 int_{-h2}^{-h1} int_{t+theta}^t rho'^T R2 rho'``,

``h12 = h2 - h1``. ``V`` does not involve ``tau(t)``, so no derivative of ``tau`` appears. With
``rho_1 = rho(t - h1)``, ``rho_t = rho(t - tau(t))``, ``rho_2 = rho(t - h2)`` and the averages
``nu_a, nu_b, nu_c`` of ``rho`` over ``[t-h1, t]``, ``[t-tau, t-h1]``, ``[t-h2, t-tau]``, the
integral over ``[t - h2, t - h1]`` is split at ``t - tau``; the Wirtinger inequality bounds each
piece by ``eta_i^T diag(R2, 3 R2) eta_i / alpha_i`` with ``alpha_1 = (tau - h1) / h12``,
``alpha_2 = 1 - alpha_1``, ``eta_1 = [rho_1 - rho_t; rho_1 + rho_t - 2 nu_b]``,
``eta_2 = [rho_t - rho_2; rho_t + rho_2 - 2 nu_c]``, and the reciprocally convex combination
lemma (Park et al. 2011, Theorem 1) bounds ``eta_1^T R~ eta_1 / alpha + eta_2^T R~ eta_2 / (1 -
alpha)`` from below by ``[eta_1; eta_2]^T [[R~, X], [X^T, R~]] [eta_1; eta_2]`` whenever that
matrix is positive, for every ``alpha`` in ``[0, 1]``. The resulting condition is affine in
``h12^2`` (the term ``rho'^T (h1^2 R1 + h12^2 R2) rho'``) and holds for every ``tau(t)`` in
``[h1, h2]``. ``bound="jensen"`` drops the ``nu`` terms (Park et al.'s Jensen form).

Modal decomposition
-------------------
When ``Pi`` is diagonalisable (well-conditioned eigenvectors), the real change of coordinates
``rho = (T kron I) eta`` (``T`` from the real and imaginary parts of its eigenvectors) splits
Eq. 13 into one block per real eigenvalue (``(A, lambda b f)``) and one per complex pair
(``(I2 kron A, [[alpha, beta], [-beta, alpha]] kron b f)``), all sharing the same delay. An LMI on
the full system is feasible iff it is feasible on every block (congruence in one direction,
restriction to a block's subspace in the other), so the LMIs above are solved per block in one
problem, which is exact and scales linearly in N. The certificate is mapped back to the
original coordinates and checked there against the full ``M``, ``N`` with numpy.

Norm bound (Eq. 26-27)
----------------------
The paper bounds ``tau ||N||^2 lambda_max(R) < lambda_min(Q)``: by the Rayleigh quotient this
makes the block ``tau N^T R N - Q`` of its printed LMI negative. It is a sufficient condition for
that one block, given ``Q`` and ``R``; it is not by itself a stability guarantee.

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

The loop as simulated (sampled, zero-order hold, integer-step delay)
--------------------------------------------------------------------
:func:`validation.loop.simulate.simulate` measures ``x_k`` at ``t = k h``, forms ``rho_k``,
reads ``rho_{k-d}`` and holds ``u_k = -(Pi kron F) rho_{k-d}`` over ``[k h, (k + 1) h)`` on the
exact plant. Per axis ``rho_{k+1} = Ad rho_k - (Pi kron Bd f) rho_{k-d}`` with
``(Ad, Bd)`` the zero-order-hold discretisation of ``(A, b)`` (``Ad = [[1, h], [0, 1]]``,
``Bd = [h^2/2, h]^T`` without lag; ``expm`` of the augmented matrix with it). Its spectral radius
is that of the companion (augmented-state) matrix of ``[rho_k; ...; rho_{k-d}]``
(:func:`delayed_recursion_spectral_radius`). Per mode ``lambda`` of Pi the characteristic
polynomial is ``det(z^{d+1} I - z^d Ad + lambda Bd f) = z^{d(m-1)} (z^d c(z) + lambda n(z))``
with ``c(z) = det(z I - Ad)`` and ``n(z) = det(z I - Ad + Bd f) - c(z)`` (matrix determinant
lemma; ``m`` states per axis), a polynomial of degree ``d + m`` instead of a matrix of order
``N m (d + 1)`` (:func:`discrete_spectral_radius`). This holds for any Pi when all links share
one delay: a Schur triangularisation of Pi makes the recursion block-triangular.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from scipy.linalg import expm, schur
from scipy.optimize import brentq
from scipy.sparse.linalg import eigs
from wingman.controllers.model import axis_matrices
from wingman.controllers.topology import Topology

STRICTNESS = 1e-7  # smallest margin t (trace-normalised) counted as strictly feasible
SOLVERS = ("CLARABEL", "SCS")
MODAL_COND_MAX = 1e6  # largest eigenvector condition number for the modal decomposition
# Largest state dimension for which the Jensen LMI is solved as one dense problem: one Clarabel
# solve took 37 s at 32 states (16 followers) on this project's 2-core machine, and its KKT system
# needs 44 GB at 128; above it, and for a defective Pi, it is solved block by block.
MAX_WHOLE_LMI_STATES = 16
PROBE_FRACTIONS = (0.01, 0.05, 0.2, 0.5)  # first feasible probes below tau_hi (bracket fractions)
# Solver outcomes the block LMIs accept without trying the next solver: an inaccurate optimum is
# checked like any other certificate, an inaccurate infeasibility counts as "not certified".
SETTLED = ("optimal", "optimal_inaccurate", "infeasible", "infeasible_inaccurate", "unbounded")


@dataclass(frozen=True)
class ClosedLoop:
    """Per-axis closed loop of Eq. 13, ``rho' = M rho - N rho(t - tau)``.

    Parameters
    ----------
    pi : numpy.ndarray
        ``(N, N)`` coupling matrix ``Pi`` of Appendix C.
    position_gain, velocity_gain : float
        ``f_p`` and ``f_v`` of ``F``.
    lag_s : float, optional
        First-order inner-loop lag ``T`` between command and acceleration, ``a' = (u - a) / T``
        (0: none, the paper's double integrator).
    """

    pi: np.ndarray
    position_gain: float
    velocity_gain: float
    lag_s: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lag_s) and self.lag_s >= 0):
            raise ValueError(f"lag_s must be finite and >= 0, got {self.lag_s}")

    @property
    def n_followers(self) -> int:
        """Number of followers N."""
        return self.pi.shape[0]

    def axis_model(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One follower on one axis: ``(A, b, f)`` with ``u = -f rho`` before coupling.

        Returns
        -------
        tuple of numpy.ndarray
            ``(A2, b2, [f_p, f_v])`` without lag; ``(A3, b3, [f_p, f_v, 0])`` with it.
        """
        a2, b2 = axis_matrices()
        fp, fv, lag = self.position_gain, self.velocity_gain, self.lag_s
        if lag == 0:
            return a2, b2, np.array([[fp, fv]])
        a3 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0 / lag]])
        b3 = np.array([[0.0], [0.0], [1.0 / lag]])
        return a3, b3, np.array([[fp, fv, 0.0]])

    @property
    def m(self) -> np.ndarray:
        """``M = I_N kron A2`` (``2N x 2N``), or ``I_N kron A3`` with a lag."""
        a, _, _ = self.axis_model()
        return np.kron(np.eye(self.pi.shape[0]), a)

    @property
    def n(self) -> np.ndarray:
        """``N = Pi kron (b2 f)`` (``2N x 2N``), or ``Pi kron (b3 f3)`` with a lag."""
        _, b, f = self.axis_model()
        return np.kron(self.pi, b @ f)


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


@dataclass(frozen=True)
class LmiResult:
    """Outcome of one LMI solve at a fixed delay.

    ``p``, ``q``, ``r`` are the Jensen LMI's ``P``, ``Q``, ``R``; the Legendre LMIs fill them
    with ``P``, ``S``, ``R`` and the interval LMI with ``P``, ``Q2``, ``R2``. ``matrices`` holds
    every matrix of the certificate by name, in the original coordinates of ``rho``.
    """

    tau_s: float
    feasible: bool
    margin: float
    status: str
    solver: str
    solve_time_s: float
    p: np.ndarray | None = None
    q: np.ndarray | None = None
    r: np.ndarray | None = None
    matrices: dict[str, np.ndarray] | None = field(default=None, compare=False)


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

    Above :data:`MAX_WHOLE_LMI_STATES` states, or for a defective Pi, the same (Jensen)
    inequality is solved block by block (:func:`lmi_legendre_max_tau` of order 0 on
    :meth:`DelaySystem.from_loop`).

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
    if loop.m.shape[0] > MAX_WHOLE_LMI_STATES or DelaySystem.from_loop(loop).triangular:
        return lmi_legendre_max_tau(loop, tau_hi_s, tol_s, order=0, tau_lo_s=tau_lo_s)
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


# --- Modal decomposition ------------------------------------------------------------------


def real_modal_form(
    pi: np.ndarray, cond_max: float = MODAL_COND_MAX
) -> tuple[np.ndarray, list[np.ndarray]] | None:
    """Real block-diagonalisation ``Pi T = T blockdiag(J_1, ..., J_r)`` of a coupling matrix.

    A real eigenvalue gives ``J = [[lambda]]``; a complex pair ``alpha +- j beta`` with
    eigenvector ``v_r + j v_i`` gives the columns ``v_r, v_i`` and ``J = [[alpha, beta],
    [-beta, alpha]]``.

    Parameters
    ----------
    pi : numpy.ndarray
        ``(N, N)`` real matrix.
    cond_max : float, optional
        Refuse (return None) when ``T`` is worse conditioned than this (Pi close to defective).

    Returns
    -------
    tuple or None
        ``(T, [J_1, ...])``, or None when Pi has no well-conditioned real modal form.
    """
    w, v = np.linalg.eig(pi)
    scale = max(1.0, float(np.abs(w).max()))
    cols, blocks = [], []
    for lam, vec in zip(w, v.T, strict=True):
        if abs(lam.imag) <= 1e-12 * scale:
            cols.append(vec.real / np.linalg.norm(vec.real))
            blocks.append(np.array([[lam.real]]))
        elif lam.imag > 0:
            cols += [vec.real, vec.imag]
            blocks.append(np.array([[lam.real, lam.imag], [-lam.imag, lam.real]]))
    if len(cols) != pi.shape[0]:
        return None
    t = np.column_stack(cols)
    if not np.all(np.isfinite(t)) or np.linalg.cond(t) > cond_max:
        return None
    j = np.zeros_like(pi, dtype=float)
    k = 0
    for b in blocks:
        j[k : k + len(b), k : k + len(b)] = b
        k += len(b)
    if np.linalg.norm(pi @ t - t @ j) > 1e-9 * scale * np.linalg.norm(t):
        return None
    return t, blocks


def real_schur_blocks(pi: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Diagonal blocks of the real Schur form ``Pi = Z T Z^T`` (``T`` quasi upper triangular).

    Always exists and ``Z`` is orthogonal, unlike the modal form of a defective Pi (a chain).

    Returns
    -------
    tuple
        ``(Z, [T_11, T_22, ...])``: 1x1 blocks for real eigenvalues, 2x2 for complex pairs.
    """
    t, z = schur(pi, output="real")
    blocks, k, size = [], 0, t.shape[0]
    tol = 1e-12 * max(1.0, float(np.abs(t).max()))
    while k < size:
        width = 2 if k + 1 < size and abs(t[k + 1, k]) > tol else 1
        blocks.append(t[k : k + width, k : k + width].copy())
        k += width
    return z, blocks


def _block_diagonal(mats: Sequence[np.ndarray]) -> np.ndarray:
    """Square matrices placed along the diagonal of a zero matrix."""
    size = sum(x.shape[0] for x in mats)
    out = np.zeros((size, size))
    k = 0
    for x in mats:
        out[k : k + x.shape[0], k : k + x.shape[0]] = x
        k += x.shape[0]
    return out


def _block_key(m: np.ndarray, n: np.ndarray) -> tuple[bytes, bytes]:
    """What makes two blocks the same LMI (to 12 decimals; certificates are checked anyway)."""
    return np.round(m, 12).tobytes(), np.round(n, 12).tobytes()


@dataclass(frozen=True)
class DelaySystem:
    """``rho' = M rho - N rho(t - tau)`` with a block-diagonal form used to solve LMIs.

    Attributes
    ----------
    m, n : numpy.ndarray
        The full ``(D, D)`` matrices (certificates are checked against them).
    blocks : tuple of (numpy.ndarray, numpy.ndarray)
        ``(M_i, N_i)`` of the decoupled blocks, in the order of ``eta``.
    transform : numpy.ndarray
        ``(D, D)`` change of coordinates ``rho = transform @ eta``.
    block_margins_s : tuple of float
        Exact delay margin of each block (empty when unknown); the smallest is bisected first.
    triangular : bool
        True when the blocks are the diagonal of Pi's real Schur form (Pi defective, as for a
        chain, or with no well-conditioned modal form): ``m`` and ``n`` are then the
        block-diagonal part in Schur coordinates and ``transform`` the identity. The
        characteristic quasi-polynomial of a block-triangular system is the product of its
        blocks', and a cascade of uniformly exponentially stable linear systems is one, so a
        certificate of every block certifies the loop, for a constant and a time-varying delay.
    """

    m: np.ndarray
    n: np.ndarray
    blocks: tuple[tuple[np.ndarray, np.ndarray], ...]
    transform: np.ndarray
    block_margins_s: tuple[float, ...] = ()
    triangular: bool = False

    @property
    def distinct_blocks(self) -> int:
        """How many of the blocks differ (equal blocks share one LMI: :class:`_BlockLmi`)."""
        return len({_block_key(m, n) for m, n in self.blocks})

    @property
    def critical_block(self) -> int | None:
        """Index of the block with the smallest exact margin (None if unknown or one block)."""
        if len(self.blocks) < 2 or len(self.block_margins_s) != len(self.blocks):
            return None
        return int(np.argmin(self.block_margins_s))

    @classmethod
    def plain(cls, m: np.ndarray, n: np.ndarray) -> DelaySystem:
        """One block: the system as given (no decomposition)."""
        return cls(m, n, ((m, n),), np.eye(m.shape[0]))

    @classmethod
    def from_loop(cls, loop: ClosedLoop, modal: bool = True) -> DelaySystem:
        """The loop of Eq. 13, split per mode of Pi when Pi has a real modal form.

        Parameters
        ----------
        loop : ClosedLoop
            The per-axis closed loop (with its lag, if any).
        modal : bool, optional
            False keeps the full system as one block.

        Returns
        -------
        DelaySystem
            Blocks per real mode or complex pair of Pi, or, when Pi has no well-conditioned real
            modal form (:func:`real_modal_form`), the diagonal blocks of its real Schur form.
        """
        dec = real_modal_form(loop.pi) if modal else None
        triangular = dec is None and modal
        if dec is None and not triangular:
            return cls.plain(loop.m, loop.n)
        t_pi, js = real_schur_blocks(loop.pi) if triangular else dec
        a, b, f = loop.axis_model()
        blocks = tuple((np.kron(np.eye(len(j)), a), np.kron(j, b @ f)) for j in js)
        margins = tuple(
            mode_margin(
                complex(max(np.linalg.eigvals(j), key=lambda z: z.imag)),
                loop.position_gain,
                loop.velocity_gain,
                loop.lag_s,
            ).delay_margin_s
            for j in js
        )
        if triangular:
            m, n = (_block_diagonal([blk[k] for blk in blocks]) for k in (0, 1))
            return cls(m, n, blocks, np.eye(m.shape[0]), margins, triangular=True)
        return cls(loop.m, loop.n, blocks, np.kron(t_pi, np.eye(a.shape[0])), margins)


# --- LMI machinery shared by the Legendre and interval LMIs ----------------------------------

Builder = Callable[..., tuple[list[Any], list[Any]]]


def _he(x: Any) -> Any:
    """``X + X^T`` (numpy array or cvxpy expression)."""
    return x + x.T


def _selectors(count: int, dim: int) -> list[np.ndarray]:
    """``e_i``: the ``(dim, count dim)`` matrices picking block ``i`` of a stacked vector."""
    eye = np.eye(count)
    return [np.kron(eye[i : i + 1], np.eye(dim)) for i in range(count)]


def _negative_definite(x: np.ndarray) -> bool:
    return bool(np.linalg.eigvalsh(0.5 * (x + x.T)).max() < 0)


def _positive_definite(x: np.ndarray) -> bool:
    return bool(np.linalg.eigvalsh(0.5 * (x + x.T)).min() > 0)


class _BlockLmi:
    """One cvxpy problem holding a parametrised LMI on every block of a :class:`DelaySystem`.

    ``builder(m, n, variables, parameters, bmat)`` returns the expressions that must be negative
    definite and those that must be positive definite, for numpy arrays and cvxpy expressions
    alike. The problem is ``max t`` with every negative one ``<= -t I``, every positive one
    ``>= t I`` and the traces of the symmetric variables summing to 1; a solve counts when
    ``t > STRICTNESS`` and the certificate, mapped back to the coordinates of ``rho``, passes the
    same builder evaluated in numpy on the full ``M``, ``N``. SCS is tried only when Clarabel
    errors or stops without an answer (:data:`SETTLED`): an inaccurate Clarabel optimum is
    checked like any other, which keeps the cost of a bisection bounded.

    Parameters
    ----------
    system : DelaySystem
        The blocks and their change of coordinates.
    layout : dict
        ``name -> (components, symmetric)``: a variable of a block of dimension ``d`` is
        ``(components d) x (components d)``.
    builder : callable
        As above.
    parameters : tuple of str
        Names of the non-negative cvxpy parameters the builder uses.
    roles : tuple of str
        The variables reported as ``LmiResult.p``, ``.q``, ``.r``.
    """

    def __init__(
        self,
        system: DelaySystem,
        layout: dict[str, tuple[int, bool]],
        builder: Builder,
        parameters: tuple[str, ...],
        roles: tuple[str, str, str],
    ) -> None:
        self.system = system
        self._layout, self._builder, self._roles = layout, builder, roles
        self._params = {name: cp.Parameter(nonneg=True) for name in parameters}
        self._t = cp.Variable()
        self._vars: list[dict[str, cp.Variable]] = []
        # Equal blocks (a chain's Schur form has N equal ones) share one set of variables: the
        # problem grows with the distinct blocks only (the traces of those sum to 1, so N
        # copies do not shrink the margin t to nothing), and the assembled certificate is
        # still checked on the full system.
        keys = [_block_key(m, n) for m, n in system.blocks]
        distinct = list(dict.fromkeys(keys))
        self._block_vars = [distinct.index(k) for k in keys]
        constraints = []
        trace = 0
        for key in distinct:
            m_i, n_i = system.blocks[keys.index(key)]
            d = m_i.shape[0]
            v = {
                name: cp.Variable((c * d, c * d), symmetric=sym)
                for name, (c, sym) in layout.items()
            }
            negative, positive = builder(m_i, n_i, v, self._params, cp.bmat)
            for e in negative:
                constraints.append(0.5 * (e + e.T) << -self._t * np.eye(e.shape[0]))
            for e in positive:
                constraints.append(0.5 * (e + e.T) >> self._t * np.eye(e.shape[0]))
            trace = trace + sum(cp.trace(x) for name, x in v.items() if layout[name][1])
            self._vars.append(v)
        constraints.append(trace == 1)
        self._problem = cp.Problem(cp.Maximize(self._t), constraints)

    def _assemble(self) -> dict[str, np.ndarray]:
        """The certificate in the coordinates of ``rho``: blocks scattered, then transformed."""
        dims = [m_i.shape[0] for m_i, _ in self.system.blocks]
        offsets = np.concatenate([[0], np.cumsum(dims)])
        total = int(offsets[-1])
        t_inv = np.linalg.inv(self.system.transform)
        out = {}
        for name, (c, _) in self._layout.items():
            full = np.zeros((c * total, c * total))
            for j, d, o in zip(self._block_vars, dims, offsets[:-1], strict=True):
                idx = np.concatenate([k * total + o + np.arange(d) for k in range(c)])
                full[np.ix_(idx, idx)] = self._vars[j][name].value
            k_inv = np.kron(np.eye(c), t_inv)
            out[name] = k_inv.T @ full @ k_inv
        return out

    def check(self, matrices: dict[str, np.ndarray], values: dict[str, float]) -> bool:
        """Numpy check of a certificate on the full system (eigenvalues of every block)."""
        negative, positive = self._builder(self.system.m, self.system.n, matrices, values, np.block)
        return all(_negative_definite(e) for e in negative) and all(
            _positive_definite(e) for e in positive
        )

    def _check_blocks(self, values: dict[str, float]) -> bool:
        """:meth:`check` for a block-diagonal system (the Schur blocks of a defective Pi).

        The same eigenvalues, block by distinct block, without forming the full matrices.
        """
        for j, v in enumerate(self._vars):
            m_i, n_i = self.system.blocks[self._block_vars.index(j)]
            mats = {name: x.value for name, x in v.items()}
            negative, positive = self._builder(m_i, n_i, mats, values, np.block)
            if not all(_negative_definite(e) for e in negative):
                return False
            if not all(_positive_definite(e) for e in positive):
                return False
        return True

    def _solve(self, tau_s: float, values: dict[str, float]) -> LmiResult:
        for name, value in values.items():
            self._params[name].value = value
        status, solver, elapsed = "not solved", SOLVERS[0], 0.0
        for solver in SOLVERS:
            start = time.perf_counter()
            try:
                with warnings.catch_warnings():  # an inaccurate solve is retried, then checked
                    warnings.filterwarnings("ignore", "Solution may be inaccurate")
                    self._problem.solve(solver=solver)
                status = self._problem.status
            except cp.error.SolverError as exc:
                status = f"solver error: {exc}"
            elapsed += time.perf_counter() - start
            if status in SETTLED:
                break
        margin = float(self._t.value) if self._t.value is not None else float("-inf")
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or margin <= STRICTNESS:
            return LmiResult(tau_s, False, margin, status, solver, elapsed)
        mats = self._assemble()
        ok = self._check_blocks(values) if self.system.triangular else self.check(mats, values)
        p, q, r = (mats[name] for name in self._roles)
        return LmiResult(tau_s, ok, margin, status, solver, elapsed, p, q, r, mats)


def largest_certified(
    solve: Callable[[float], LmiResult], lo_s: float, hi_s: float, tol_s: float
) -> tuple[float, LmiResult | None, list[LmiResult]]:
    """Largest certified value in ``[lo_s, hi_s]``: ``hi_s``, then probes below it, then bisection.

    The probes ``hi - f (hi - lo)`` for ``f`` in :data:`PROBE_FRACTIONS` find a feasible point
    near the top in few solves when the certificate is nearly tight; ``lo_s`` is tried last and,
    if infeasible too, nothing is certified. Feasibility is assumed monotone (certified at a
    delay, certified below it), as for every LMI of this module in practice.

    Parameters
    ----------
    solve : callable
        ``tau -> LmiResult`` (e.g. :meth:`LegendreDelayLmi.solve`, :meth:`DelayLmi.solve`).
    lo_s, hi_s : float
        Search interval in s.
    tol_s : float
        Width of the final bracket in s.

    Returns
    -------
    tau_s : float
        Largest certified value found (0 if none).
    best : LmiResult or None
        The certificate there.
    solves : list of LmiResult
        Every solve, in order.
    """
    solves = [solve(hi_s)]
    if solves[0].feasible:
        return hi_s, solves[0], solves
    bad, good, best = hi_s, None, None
    for frac in (*PROBE_FRACTIONS, 1.0):
        x = hi_s - frac * (hi_s - lo_s)
        res = solve(x)
        solves.append(res)
        if res.feasible:
            good, best = x, res
            break
        bad = x
    if good is None:
        return 0.0, None, solves
    while bad - good > tol_s:
        mid = 0.5 * (good + bad)
        res = solve(mid)
        solves.append(res)
        if res.feasible:
            good, best = mid, res
        else:
            bad = mid
    return good, best, solves


def _largest_certified_system(
    factory: Callable[[DelaySystem], Any],
    system: DelaySystem,
    lo_s: float,
    hi_s: float,
    tol_s: float,
) -> tuple[float, LmiResult | None, list[LmiResult]]:
    """:func:`largest_certified` for a block system, bisecting its critical block first.

    The system is certified iff every block is (module docstring), so the critical block alone
    (smallest exact margin) is bisected on a problem a fraction of the size; its result is then
    confirmed once on the whole system, and only if that fails is the whole system bisected
    below it. ``solves`` lists the block's solves too; ``best`` is always a whole-system one.
    """
    crit = system.critical_block
    if crit is None:
        return largest_certified(factory(system).solve, lo_s, hi_s, tol_s)
    block = DelaySystem.plain(*system.blocks[crit])
    tau, _, solves = largest_certified(factory(block).solve, lo_s, hi_s, tol_s)
    if tau == 0:
        return 0.0, None, solves
    whole = factory(system)
    res = whole.solve(tau)
    solves.append(res)
    if res.feasible:
        return tau, res, solves
    tau, best, more = largest_certified(whole.solve, lo_s, tau, tol_s)
    return tau, best, solves + more


# --- Constant delay: Jensen (order 0), Wirtinger (1), Bessel-Legendre (2, ...) ------------


def legendre_derivative_coefficients(order: int) -> np.ndarray:
    """``c_kj`` with ``L_k' = sum_j c_kj L_j`` for the shifted Legendre polynomials on [0, 1].

    ``c_kj = 2 (2j + 1)`` for ``j < k`` with ``k - j`` odd, else 0 (Seuret & Gouaisbaut 2015).

    Parameters
    ----------
    order : int
        Largest ``k``.

    Returns
    -------
    numpy.ndarray
        ``(order + 1, order + 1)`` strictly lower-triangular matrix.
    """
    c = np.zeros((order + 1, order + 1))
    for k in range(order + 1):
        for j in range(k - 1, -1, -2):
            c[k, j] = 2.0 * (2 * j + 1)
    return c


def _legendre_builder(order: int) -> Builder:
    coef = legendre_derivative_coefficients(order)

    def build(m, n, v, prm, bmat):
        d = m.shape[0]
        count = order + 2
        e = _selectors(count, d)
        ac = m @ e[0] - n @ e[1]
        omegas = []
        for k in range(order + 1):
            om = e[0] - (-1.0) ** k * e[1]
            for j in range(k):
                om = om - coef[k, j] * e[2 + j]
            omegas.append(om)
        pi1 = np.vstack([e[0], *e[2:]])
        pi2a = np.vstack([ac, np.zeros((order * d, count * d))])
        p, s, r = v["p"], v["s"], v["r"]
        phi = _he(pi1.T @ p @ pi2a) + e[0].T @ s @ e[0] - e[1].T @ s @ e[1]
        phi = phi + prm["tau_sq"] * (ac.T @ r @ ac)
        if order:
            pi2b = np.vstack([np.zeros((d, count * d)), *omegas[:order]])
            phi = phi + prm["inv_tau"] * _he(pi1.T @ p @ pi2b)
        for k, om in enumerate(omegas):
            phi = phi - (2 * k + 1) * (om.T @ r @ om)
        return [phi], [p, s, r]

    return build


class LegendreDelayLmi(_BlockLmi):
    """Bessel-Legendre LMI of order ``K`` for ``rho' = M rho - N rho(t - tau)`` (module docstring).

    ``order=1`` is the Wirtinger-based LMI (Seuret & Gouaisbaut 2013, Theorem 5), ``order=2``
    the second-order Bessel-Legendre LMI (Seuret & Gouaisbaut 2015, Theorem 3), ``order=0`` the
    Jensen LMI. Built once per system, with ``1/tau`` and ``tau^2`` as parameters.

    Parameters
    ----------
    system : DelaySystem
        The delay system (per-mode blocks when available, see :meth:`DelaySystem.from_loop`).
    order : int, optional
        ``K``.
    """

    def __init__(self, system: DelaySystem, order: int = 1) -> None:
        if order < 0:
            raise ValueError(f"order must be >= 0, got {order}")
        self.order = order
        layout = {"p": (order + 1, True), "s": (1, True), "r": (1, True)}
        super().__init__(
            system, layout, _legendre_builder(order), ("inv_tau", "tau_sq"), ("p", "s", "r")
        )

    def solve(self, tau_s: float) -> LmiResult:
        """Solve at delay ``tau_s > 0`` (Clarabel, SCS as fallback) and check the certificate."""
        if not tau_s > 0:
            raise ValueError(f"tau_s must be > 0, got {tau_s}")
        return self._solve(tau_s, {"inv_tau": 1.0 / tau_s, "tau_sq": tau_s**2})


def lmi_legendre_max_tau(
    loop: ClosedLoop,
    tau_hi_s: float,
    tol_s: float = 1e-3,
    order: int = 1,
    tau_lo_s: float = 1e-3,
) -> tuple[float, LmiResult | None, list[LmiResult]]:
    """Largest delay the order-``K`` Bessel-Legendre LMI certifies, in ``[tau_lo_s, tau_hi_s]``.

    Parameters
    ----------
    loop : ClosedLoop
        The per-axis closed loop (with its lag, if any).
    tau_hi_s : float
        Upper end of the search (the exact margin: the LMI is only sufficient).
    tol_s : float, optional
        Bisection tolerance in s.
    order : int, optional
        0 Jensen, 1 Wirtinger, 2 second-order Bessel-Legendre, ...
    tau_lo_s : float, optional
        Smallest delay tried; infeasible there means nothing is certified (returns 0).

    Returns
    -------
    tau_s : float
        Largest certified delay (0 if none).
    best : LmiResult or None
        The certificate at that delay.
    solves : list of LmiResult
        Every solve, in order.
    """
    return _largest_certified_system(
        lambda system: LegendreDelayLmi(system, order),
        DelaySystem.from_loop(loop),
        tau_lo_s,
        tau_hi_s,
        tol_s,
    )


def lmi_wirtinger_max_tau(
    loop: ClosedLoop, tau_hi_s: float, tol_s: float = 1e-3
) -> tuple[float, LmiResult | None, list[LmiResult]]:
    """Largest delay the Wirtinger-based LMI certifies (Seuret & Gouaisbaut 2013, Theorem 5).

    :func:`lmi_legendre_max_tau` with ``order=1``; same arguments and returns.
    """
    return lmi_legendre_max_tau(loop, tau_hi_s, tol_s, order=1)


def lmi_bessel_max_tau(
    loop: ClosedLoop, tau_hi_s: float, tol_s: float = 1e-3, order: int = 2
) -> tuple[float, LmiResult | None, list[LmiResult]]:
    """Largest delay the Bessel-Legendre LMI of ``order`` certifies (Seuret & Gouaisbaut 2015).

    :func:`lmi_legendre_max_tau` with ``order=2`` by default; same arguments and returns.
    """
    return lmi_legendre_max_tau(loop, tau_hi_s, tol_s, order=order)


# --- Interval time-varying delay, no bound on its derivative -----------------------------


def _interval_builder(tau_min_s: float, wirtinger: bool) -> Builder:
    h1 = tau_min_s

    def build(m, n, v, prm, bmat):
        d = m.shape[0]
        names = ["x", *(["x1"] if h1 > 0 else []), "xt", "x2"]
        if wirtinger:
            names += [*(["na"] if h1 > 0 else []), "nb", "nc"]
        e = dict(zip(names, _selectors(len(names), d), strict=True))
        e1 = e.get("x1", e["x"])  # rho(t - h1) is rho(t) when h1 = 0
        ac = m @ e["x"] - n @ e["xt"]
        p, q2, r2, x = v["p"], v["q2"], v["r2"], v["x"]
        phi = e1.T @ q2 @ e1 - e["x2"].T @ q2 @ e["x2"]
        phi = phi + prm["h12_sq"] * (ac.T @ r2 @ ac)
        positive = [p, q2, r2]
        if h1 > 0:
            q1, r1 = v["q1"], v["r1"]
            phi = phi + e["x"].T @ q1 @ e["x"] - e1.T @ q1 @ e1 + h1**2 * (ac.T @ r1 @ ac)
            zeta = e["x"] - e1
            phi = phi - zeta.T @ r1 @ zeta
            if wirtinger:
                omega = e["x"] + e1 - 2.0 * e["na"]
                phi = phi - 3.0 * (omega.T @ r1 @ omega)
            positive += [q1, r1]
        zeta1, zeta2 = e1 - e["xt"], e["xt"] - e["x2"]
        if wirtinger:
            eta = np.vstack(
                [zeta1, e1 + e["xt"] - 2.0 * e["nb"], zeta2, e["xt"] + e["x2"] - 2.0 * e["nc"]]
            )
            zero = np.zeros((d, d))
            r_tilde = bmat([[r2, zero], [zero, 3.0 * r2]])
        else:
            eta = np.vstack([zeta1, zeta2])
            r_tilde = r2
        rcc = bmat([[r_tilde, x], [x.T, r_tilde]])
        phi = phi - eta.T @ rcc @ eta
        if not wirtinger:
            return [phi + _he(e["x"].T @ p @ ac)], [*positive, rcc]
        # V1 = z^T P z, z = [rho; int_{t-h1}^t rho; int_{t-h2}^{t-h1} rho] (the first integral
        # only when h1 > 0), z' = H xi. The last integral is (tau - h1) nu_b + (h2 - tau) nu_c:
        # affine in tau(t), so the condition is imposed at tau = h1 and at tau = h2.
        first = [e["x"], *([h1 * e["na"]] if h1 > 0 else [])]
        h = np.vstack([ac, *([e["x"] - e1] if h1 > 0 else []), e1 - e["x2"]])
        k = len(first) * d
        base = phi + _he(np.vstack(first).T @ p[:k, :] @ h)
        vertices = [base + prm["h12"] * _he(e[nu].T @ p[k:, :] @ h) for nu in ("nc", "nb")]
        return vertices, [*positive, rcc]

    return build


class IntervalDelayLmi(_BlockLmi):
    """LMI for ``rho' = M rho - N rho(t - tau(t))``, ``tau_min <= tau(t) <= tau_max``, any rate.

    The functional and bounds of the module docstring (Park, Ko & Jeong 2011 with the
    reciprocally convex combination lemma; Wirtinger bounds per Seuret & Gouaisbaut 2013). Built
    once for a given ``tau_min``, with ``(tau_max - tau_min)^2`` as the parameter.

    Parameters
    ----------
    system : DelaySystem
        The delay system.
    tau_min_s : float
        Lower end ``h1`` of the delay range (>= 0).
    bound : {"wirtinger", "jensen"}, optional
        Integral inequality used on each piece.
    """

    def __init__(
        self,
        system: DelaySystem,
        tau_min_s: float,
        bound: Literal["wirtinger", "jensen"] = "wirtinger",
    ) -> None:
        if not (math.isfinite(tau_min_s) and tau_min_s >= 0):
            raise ValueError(f"tau_min_s must be finite and >= 0, got {tau_min_s}")
        if bound not in ("wirtinger", "jensen"):
            raise ValueError(f"bound must be 'wirtinger' or 'jensen', got {bound!r}")
        self.tau_min_s = tau_min_s
        wirtinger = bound == "wirtinger"
        layout = {
            "p": ((3 if tau_min_s > 0 else 2) if wirtinger else 1, True),
            "q2": (1, True),
            "r2": (1, True),
            "x": (2 if wirtinger else 1, False),
        }
        if tau_min_s > 0:
            layout |= {"q1": (1, True), "r1": (1, True)}
        super().__init__(
            system,
            layout,
            _interval_builder(tau_min_s, wirtinger),
            ("h12", "h12_sq"),
            ("p", "q2", "r2"),
        )

    def solve(self, tau_max_s: float) -> LmiResult:
        """Certify the range ``[tau_min_s, tau_max_s]`` (``LmiResult.tau_s`` is ``tau_max_s``)."""
        if not tau_max_s >= self.tau_min_s:
            raise ValueError(f"tau_max_s ({tau_max_s}) must be >= tau_min_s ({self.tau_min_s})")
        h12 = tau_max_s - self.tau_min_s
        return self._solve(tau_max_s, {"h12": h12, "h12_sq": h12**2})


def lmi_interval_max_tau(
    loop: ClosedLoop,
    tau_min_s: float,
    tau_hi_s: float,
    tol_s: float = 1e-3,
    bound: Literal["wirtinger", "jensen"] = "wirtinger",
) -> tuple[float, LmiResult | None, list[LmiResult]]:
    """Largest ``tau_max`` such that every ``tau(t)`` in ``[tau_min_s, tau_max]`` is certified.

    No bound on the rate of ``tau(t)`` is assumed (the paper's delay jumps, Sec. 5.3).

    Parameters
    ----------
    loop : ClosedLoop
        The per-axis closed loop (with its lag, if any).
    tau_min_s : float
        Smallest delay of the range.
    tau_hi_s : float
        Upper end of the search (the constant-delay exact margin bounds any answer).
    tol_s : float, optional
        Bisection tolerance in s.
    bound : {"wirtinger", "jensen"}, optional
        Integral inequality of the LMI.

    Returns
    -------
    tau_max_s : float
        Largest certified upper end (0 if not even ``[tau_min_s, tau_min_s]`` is certified).
    best : LmiResult or None
        The certificate at that ``tau_max``.
    solves : list of LmiResult
        Every solve, in order.
    """
    if tau_hi_s < tau_min_s:
        return 0.0, None, []
    return _largest_certified_system(
        lambda system: IntervalDelayLmi(system, tau_min_s, bound),
        DelaySystem.from_loop(loop),
        tau_min_s,
        tau_hi_s,
        tol_s,
    )


# --- The sampled loop as simulated ----------------------------------------------------------


def zoh_discretise(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``x_{k+1} = Ad x_k + Bd u_k`` of ``x' = A x + B u``.

    ``[[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] dt)`` (Van Loan, IEEE TAC 23 (1978) 395-404).

    Parameters
    ----------
    a, b : numpy.ndarray
        ``(n, n)`` and ``(n, m)`` continuous-time matrices.
    dt_s : float
        Sample period in s.

    Returns
    -------
    tuple of numpy.ndarray
        ``(Ad, Bd)``.
    """
    n, k = b.shape
    big = np.zeros((n + k, n + k))
    big[:n, :n], big[:n, n:] = a, b
    e = expm(big * dt_s)
    return e[:n, :n], e[:n, n:]


def companion_matrix(
    a: np.ndarray, delayed: Sequence[tuple[np.ndarray, int]], sparse: bool = False
) -> np.ndarray | sp.csr_matrix:
    """Augmented-state matrix of ``x_{k+1} = A x_k + sum_j B_j x_{k - d_j}``.

    The state is ``[x_k; x_{k-1}; ...; x_{k-D}]``, ``D = max d_j``: the first block row holds
    ``A`` and the ``B_j`` in the columns of their delays, the rest shifts the history down.

    Parameters
    ----------
    a : numpy.ndarray
        ``(n, n)``.
    delayed : sequence of (numpy.ndarray, int)
        ``(B_j, d_j)`` pairs, ``d_j >= 0`` steps (terms with equal delays add up).
    sparse : bool, optional
        Return a ``scipy.sparse`` CSR matrix.

    Returns
    -------
    numpy.ndarray or scipy.sparse.csr_matrix
        ``(n (D + 1), n (D + 1))``.
    """
    n = a.shape[0]
    depth = max((d for _, d in delayed), default=0)
    if any(d < 0 for _, d in delayed):
        raise ValueError("delays must be >= 0 steps")
    top = np.zeros((n, n * (depth + 1)))
    top[:, :n] = a
    for b, d in delayed:
        top[:, d * n : (d + 1) * n] += b
    if not sparse:
        out = np.zeros((n * (depth + 1), n * (depth + 1)))
        out[:n] = top
        out[n:, :-n] = np.eye(n * depth)
        return out
    shift = sp.hstack([sp.eye(n * depth), sp.csr_matrix((n * depth, n))]) if depth else None
    rows = [sp.csr_matrix(top)] + ([shift] if shift is not None else [])
    return sp.vstack(rows, format="csr")


def delayed_recursion_spectral_radius(
    a: np.ndarray, delayed: Sequence[tuple[np.ndarray, int]], dense_max_dim: int = 1500
) -> float:
    """Spectral radius of ``x_{k+1} = A x_k + sum_j B_j x_{k - d_j}`` (several delays allowed).

    Dense eigenvalues of :func:`companion_matrix` up to ``dense_max_dim``; above it, the largest
    eigenvalues in modulus by ARPACK (implicitly restarted Arnoldi, 40 eigenvalues, a 300-vector
    Krylov space) on the sparse matrix. A delay crowds ``n D`` eigenvalues near the unit circle,
    which slows Arnoldi down: measured on this project's 2-core machine, 1.6 s at dimension
    3232 (N = 16, d = 100; dense: 24 s) and 45 s at 19 328 (N = 64, d = 150). For the formation
    loop with one delay shared by all links, :func:`discrete_spectral_radius` (per mode of Pi)
    takes 0.9 s at N = 64, d = 150; this routine is for what does not decouple (per-link delays).

    Parameters
    ----------
    a : numpy.ndarray
        ``(n, n)``.
    delayed : sequence of (numpy.ndarray, int)
        ``(B_j, d_j)`` pairs.
    dense_max_dim : int, optional
        Largest augmented dimension handled densely (at least 32).

    Returns
    -------
    float
        ``max |z|`` over the eigenvalues (< 1: asymptotically stable).
    """
    n = a.shape[0]
    depth = max((d for _, d in delayed), default=0)
    dim = n * (depth + 1)
    if dim <= max(dense_max_dim, 32):  # ARPACK needs room for its Krylov basis
        return float(np.abs(np.linalg.eigvals(companion_matrix(a, delayed))).max())
    mat = companion_matrix(a, delayed, sparse=True)
    vals = eigs(mat, k=40, which="LM", ncv=min(dim - 1, 300), tol=1e-12, return_eigenvectors=False)
    return float(np.abs(vals).max())


def _mode_polynomials(ad: np.ndarray, bd_f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``c(z) = det(z I - Ad)`` and ``n(z) = det(z I - Ad + Bd f) - c(z)`` (without its 0 lead)."""
    c = np.poly(ad)
    return c, (np.poly(ad - bd_f) - c)[1:]


def _mode_radius(c: np.ndarray, n_poly: np.ndarray, lam: complex, steps: int) -> float:
    """Largest root modulus of ``z^d c(z) + lambda n(z)``."""
    real = abs(lam.imag) <= 1e-12 * max(1.0, abs(lam))
    coeffs = np.zeros(len(c) + steps, dtype=float if real else complex)
    coeffs[: len(c)] = c
    coeffs[-len(n_poly) :] += (lam.real if real else lam) * n_poly
    roots = np.roots(coeffs)
    return float(np.abs(roots).max()) if roots.size else 0.0


def distinct_eigenvalues(pi: np.ndarray) -> list[complex]:
    """Eigenvalues of Pi that give distinct mode radii.

    Repeated ones (to 1e-12 relative) are listed once, and of a conjugate pair of a real Pi only
    the one with positive imaginary part (its mode polynomial is the conjugate of the other's,
    with conjugate roots).
    """
    lams = np.linalg.eigvals(pi)
    if np.isrealobj(pi):
        lams = lams[lams.imag >= -1e-12 * np.maximum(1.0, np.abs(lams))]
    out: list[complex] = []
    for lam in lams:
        if not any(abs(lam - mu) <= 1e-12 * max(1.0, abs(mu)) for mu in out):
            out.append(complex(lam))
    return out


def discrete_axis_model(loop: ClosedLoop, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Ad, Bd, f)`` of one follower on one axis sampled with a zero-order hold at ``dt_s``."""
    a, b, f = loop.axis_model()
    ad, bd = zoh_discretise(a, b, dt_s)
    return ad, bd, f


def discrete_spectral_radius(loop: ClosedLoop, dt_s: float, delay_steps: int) -> float:
    """Spectral radius of the sampled loop ``rho_{k+1} = Ad rho_k - (Pi kron Bd f) rho_{k-d}``.

    Per mode of Pi, from the polynomial ``z^d c(z) + lambda n(z)`` (module docstring).

    Parameters
    ----------
    loop : ClosedLoop
        The per-axis closed loop (with its lag, if any).
    dt_s : float
        Control period in s.
    delay_steps : int
        Delay ``d`` in control steps, shared by every link.

    Returns
    -------
    float
        ``max |z|`` (< 1: the sampled formation loop is asymptotically stable).
    """
    if delay_steps < 0:
        raise ValueError(f"delay_steps must be >= 0, got {delay_steps}")
    ad, bd, f = discrete_axis_model(loop, dt_s)
    c, n_poly = _mode_polynomials(ad, bd @ f)
    return max(_mode_radius(c, n_poly, lam, delay_steps) for lam in distinct_eigenvalues(loop.pi))


@dataclass(frozen=True)
class DiscreteMargin:
    """Delay margin of the sampled loop on its control grid (:func:`discrete_delay_margin`).

    Attributes
    ----------
    dt_s, lag_s : float
        Control period and inner-loop lag used.
    margin_steps : int or None
        Largest ``d`` such that every delay ``0..d`` steps is stable; None if ``d = 0`` is not.
    margin_s : float or None
        ``margin_steps * dt_s``.
    first_unstable_step : int or None
        Smallest unstable delay step; None if every step up to ``max_steps`` is stable.
    radii : numpy.ndarray
        Spectral radius at delay steps ``0, 1, ...`` up to the first unstable one (or
        ``max_steps``).
    """

    dt_s: float
    lag_s: float
    margin_steps: int | None
    margin_s: float | None
    first_unstable_step: int | None
    radii: np.ndarray


def discrete_delay_margin(
    loop: ClosedLoop,
    dt_s: float,
    max_steps: int | None = None,
    lag_s: float | None = None,
) -> DiscreteMargin:
    """Largest delay on the control grid for which the sampled loop is stable at every step.

    Scans ``d = 0, 1, ...`` with :func:`discrete_spectral_radius` until the first unstable step
    (radius >= 1).

    Parameters
    ----------
    loop : ClosedLoop
        The per-axis closed loop.
    dt_s : float
        Control period in s.
    max_steps : int, optional
        Last delay step examined; by default twice the continuous exact margin plus 10 steps.
    lag_s : float, optional
        Inner-loop lag ``T`` (``a' = (u - a) / T``, discretised exactly); defaults to
        ``loop.lag_s``.

    Returns
    -------
    DiscreteMargin
        Margin in steps and s, first unstable step and the radii.
    """
    if lag_s is not None and lag_s != loop.lag_s:
        loop = ClosedLoop(loop.pi, loop.position_gain, loop.velocity_gain, lag_s)
    if max_steps is None:
        margin_s, _, _ = exact_delay_margin(loop)
        max_steps = math.ceil(2.0 * margin_s / dt_s) + 10
    ad, bd, f = discrete_axis_model(loop, dt_s)
    c, n_poly = _mode_polynomials(ad, bd @ f)
    lams = distinct_eigenvalues(loop.pi)
    radii = []
    first = None
    for d in range(max_steps + 1):
        radii.append(max(_mode_radius(c, n_poly, lam, d) for lam in lams))
        if radii[-1] >= 1.0:
            first = d
            break
    last_stable = (first - 1 if first is not None else max_steps) if radii[0] < 1 else None
    margin_s = last_stable * dt_s if last_stable is not None else None
    return DiscreteMargin(dt_s, loop.lag_s, last_stable, margin_s, first, np.array(radii))


def observer_spectral_radius(topology: Topology, correction: np.ndarray, dt_s: float) -> float:
    """Spectral radius of the sampled observer error of Eq. 5-7 (one control period).

    The estimation error ``e_i = xhat_0i - x_0`` obeys ``e' = (I kron A2 - (L + G) kron K_c) e``
    (Appendix B) and :class:`controllers.observer.DiscreteObserver` integrates it exactly, so
    the radius is that of ``expm((I kron A2 - (L + G) kron K_c) dt)``. The observer is a cascade
    ahead of the formation loop (its outputs are not delayed): the sampled loop is stable iff
    this radius and :func:`discrete_spectral_radius` are both below 1.

    Parameters
    ----------
    topology : Topology
        The graph.
    correction : numpy.ndarray
        2x2 per-axis correction gain ``K_c``.
    dt_s : float
        Control period in s.

    Returns
    -------
    float
        ``max |z|`` of the observer's transition matrix.
    """
    a2, _ = axis_matrices()
    h = topology.observer_matrix()
    a_e = np.kron(np.eye(topology.n_followers), a2) - np.kron(h, correction)
    return float(np.abs(np.linalg.eigvals(expm(a_e * dt_s))).max())


def network_spectral_radius(
    loop: ClosedLoop,
    dt_s: float,
    delay_steps: np.ndarray,
    broadcast_steps: int = 1,
) -> float:
    """Per-step spectral radius of the sampled loop with per-link delays and a broadcast period.

    Follower ``i`` uses its own error ``delay_steps[i, i]`` steps late every step (the paper's
    processing delay) and the newest message of each neighbour ``j`` that has arrived: sent at
    the last broadcast step at or before ``k - delay_steps[i, j]``, so its age is
    ``d_ij + ((k - d_ij) mod m)`` with ``m = broadcast_steps`` (held between broadcasts, as in
    :class:`controllers.network.Network`). Eq. 11 then reads
    ``rho_i(k+1) = Ad rho_i(k) - Bd f sum_j Pi_ij rho_j(k - age_ij(k))``. With ``m = 1`` the
    system is time-invariant (several delays, :func:`delayed_recursion_spectral_radius`); with
    ``m > 1`` it is ``m``-periodic, and its stability is exactly that of the monodromy matrix,
    the product of the ``m`` augmented one-step maps: the radius returned is that of the
    monodromy to the power ``1/m`` (< 1: asymptotically stable).

    Parameters
    ----------
    loop : ClosedLoop
        The per-axis closed loop (Pi, f_p, f_v, lag).
    dt_s : float
        Control period.
    delay_steps : numpy.ndarray
        ``(N, N)`` latency per link in control steps (receiver, sender), own on the diagonal.
    broadcast_steps : int, optional
        Control steps between two broadcasts of a follower.

    Returns
    -------
    float
        The spectral radius per control step.
    """
    ad, bd, f = discrete_axis_model(loop, dt_s)
    n, ns = loop.pi.shape[0], ad.shape[0]
    d = np.asarray(delay_steps, dtype=int)
    m = int(broadcast_steps)
    if m == 1:
        terms = []
        for lag_steps in np.unique(d):
            mask = np.where(d == lag_steps, loop.pi, 0.0)
            terms.append((-np.kron(mask, bd @ f.reshape(1, -1)), int(lag_steps)))
        a = np.kron(np.eye(n), ad)
        zero = [t for t in terms if t[1] == 0]
        if zero:  # a zero delay acts at once: into A
            a = a + sum(t[0] for t in zero)
            terms = [t for t in terms if t[1] != 0]
        return (
            delayed_recursion_spectral_radius(a, terms)
            if terms
            else float(np.abs(np.linalg.eigvals(a)).max())
        )
    depth = int(d.max()) + m  # oldest error any receiver can hold
    size = n * ns * depth
    monodromy = np.eye(size)
    for phase in range(m):
        step = np.zeros((size, size))
        step[n * ns :, : size - n * ns] = np.eye(size - n * ns)  # shift the history
        for i in range(n):
            rows = slice(i * ns, (i + 1) * ns)
            step[rows, i * ns : (i + 1) * ns] += ad
            for j in range(n):
                if loop.pi[i, j] == 0:
                    continue
                age = d[i, j] if i == j else d[i, j] + (phase - d[i, j]) % m
                cols = slice(age * n * ns + j * ns, age * n * ns + (j + 1) * ns)
                step[rows, cols] -= loop.pi[i, j] * (bd @ f.reshape(1, -1))
        monodromy = step @ monodromy
    return float(np.abs(np.linalg.eigvals(monodromy)).max() ** (1.0 / m))
