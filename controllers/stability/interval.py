r"""Interval time-varying delay with no bound on its rate: the LMI certifying [h1, h2].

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
"""

from __future__ import annotations

import math
from typing import Literal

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
