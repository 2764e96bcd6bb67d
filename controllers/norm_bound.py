"""Eq. 26-27 judged over every certificate: the range of the norm bound at a fixed delay.

Eq. 26-27 bounds the delay by ``tau < lambda_min(Q) / (lambda_max(R) ||N||^2)`` with the ``Q``,
``R`` of a Lyapunov-Krasovskii certificate (Eq. 25). A certificate is not unique: every
``(P, Q, R)`` that makes the Jensen LMI of :class:`wingman.controllers.stability.DelayLmi`
negative definite at ``tau`` is one, and the bound moves with the choice. The ratio is
invariant to scaling the certificate, so its supremum over certificates is one SDP
(``R <= I``, maximise ``t`` with ``Q >= t I``) and its infimum is approached by making ``Q``
nearly singular (``Q >= eps I`` alone): the bound is a property of the certificate the solver
returns, not of the loop, and where its supremum exceeds the exact delay margin the condition
is no stability test at all.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
from wingman.controllers.stability import SOLVERS, ClosedLoop

EPS = 1e-7  # strictness of every definite constraint (the LMI is homogeneous)


def _certificate(loop: ClosedLoop, tau_s: float):
    m, n = loop.m, loop.n
    d = m.shape[0]
    p, q, r = (cp.Variable((d, d), symmetric=True) for _ in range(3))
    it = 1.0 / tau_s
    lmi = cp.bmat(
        [
            [p @ m + m.T @ p + q - it * r, -p @ n + it * r, m.T @ r],
            [(-p @ n + it * r).T, -q - it * r, -n.T @ r],
            [(m.T @ r).T, (-n.T @ r).T, -it * r],
        ]
    )
    eye = np.eye(d)
    base = [0.5 * (lmi + lmi.T) << -EPS * np.eye(3 * d), p >> EPS * eye, r >> EPS * eye]
    return p, q, r, base, eye


def _solve(problem: cp.Problem) -> str:
    for solver in SOLVERS:
        try:
            problem.solve(solver=solver)
        except cp.error.SolverError:
            continue
        if problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE, cp.INFEASIBLE):
            break
    return problem.status


def _feasible(loop: ClosedLoop, tau_s: float, p, q, r) -> bool:
    """Independent numpy check that ``(P, Q, R)`` certify ``tau_s`` (the LMI, definiteness)."""
    m, n, it = loop.m, loop.n, 1.0 / tau_s
    lmi = np.block(
        [
            [p @ m + m.T @ p + q - it * r, -p @ n + it * r, m.T @ r],
            [(-p @ n + it * r).T, -q - it * r, -n.T @ r],
            [(m.T @ r).T, (-n.T @ r).T, -it * r],
        ]
    )
    definite = all(np.linalg.eigvalsh(0.5 * (x + x.T)).min() > 0 for x in (p, q, r))
    return bool(np.linalg.eigvalsh(0.5 * (lmi + lmi.T)).max() < 0 and definite)


def _bound(loop: ClosedLoop, q: np.ndarray, r: np.ndarray) -> float:
    n_norm = np.linalg.norm(loop.n, 2)
    return float(np.linalg.eigvalsh(q).min() / (np.linalg.eigvalsh(r).max() * n_norm**2))


def norm_bound_range(loop: ClosedLoop, tau_s: float) -> dict:
    """The smallest and largest Eq. 26-27 bound over the certificates feasible at ``tau_s``.

    Parameters
    ----------
    loop : ClosedLoop
        The per-axis closed loop of Eq. 13.
    tau_s : float
        The delay the certificates must certify (the paper's 0.2 s).

    Returns
    -------
    dict
        ``max_s`` (the supremum, from the SDP), ``min_s`` (the smallest bound found with ``Q``
        pushed toward singular: the infimum is 0), ``status``; ``None`` values when no
        certificate exists at ``tau_s``.
    """
    p, q, r, base, eye = _certificate(loop, tau_s)
    t = cp.Variable()
    best = cp.Problem(cp.Maximize(t), [*base, q >> t * eye, r << eye])
    status = _solve(best)
    if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or q.value is None:
        return {"max_s": None, "min_s": None, "status": status}
    if not _feasible(loop, tau_s, p.value, q.value, r.value):
        return {"max_s": None, "min_s": None, "status": "the solution fails the numpy check"}
    top = _bound(loop, q.value, r.value)
    # the smallest: Q as small as the LMI lets it be along one direction, R normalised
    vec = np.linalg.eigh(q.value)[1]
    v = vec[:, 0]
    worst = cp.Problem(cp.Minimize(v @ q @ v), [*base, q >> EPS * eye, cp.trace(r) == 1])
    _solve(worst)
    ok = q.value is not None and _feasible(loop, tau_s, p.value, q.value, r.value)
    low = _bound(loop, q.value, r.value) if ok else None
    return {"max_s": top, "min_s": low, "status": status}
