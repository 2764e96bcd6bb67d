r"""Constant-delay LMIs of Wirtinger and Bessel-Legendre order (Seuret & Gouaisbaut).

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
"""

from __future__ import annotations

import numpy as np
from wingman.controllers.stability.blocks import (
    Builder,
    _BlockLmi,
    _he,
    _largest_certified_system,
    _selectors,
)
from wingman.controllers.stability.loop import ClosedLoop, LmiResult
from wingman.controllers.stability.modal import DelaySystem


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
