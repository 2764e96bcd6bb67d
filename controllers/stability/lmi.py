r"""The Lyapunov-Krasovskii LMI of Eq. 25 (Jensen) and the norm bound of Eq. 26-27.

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
"""

from __future__ import annotations

import time

import cvxpy as cp
import numpy as np
from wingman.controllers.stability.legendre import lmi_legendre_max_tau
from wingman.controllers.stability.loop import (
    MAX_WHOLE_LMI_STATES,
    SOLVERS,
    STRICTNESS,
    ClosedLoop,
    LmiResult,
    bisect_certified,
)
from wingman.controllers.stability.modal import DelaySystem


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
    return bisect_certified(lmi.solve, lo, hi, best, tol_s, solves)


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
