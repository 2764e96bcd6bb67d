r"""LMIs over the blocks of the modal form, in one problem; the largest certified delay."""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from typing import Any

import cvxpy as cp
import numpy as np
from wingman.controllers.stability.loop import (
    PROBE_FRACTIONS,
    SETTLED,
    SOLVERS,
    STRICTNESS,
    LmiResult,
    bisect_certified,
)
from wingman.controllers.stability.modal import DelaySystem, _block_key

Builder = Callable[..., tuple[list[Any], list[Any]]]  # an LMI's blocks from its variables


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
    return bisect_certified(solve, good, bad, best, tol_s, solves)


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
