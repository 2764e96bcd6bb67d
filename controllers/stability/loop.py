r"""The closed loop of Eq. 13, the outcome of an LMI solve, and the settings the LMIs share."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from wingman.controllers.model import axis_matrices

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


def bisect_certified(
    solve: Callable[[float], LmiResult],
    good: float,
    bad: float,
    best: LmiResult | None,
    tol_s: float,
    solves: list[LmiResult],
) -> tuple[float, LmiResult | None, list[LmiResult]]:
    """Bisect between a certified delay ``good`` and an uncertified ``bad`` to ``tol_s``.

    Returns the largest certified delay found, its certificate and every solve, in order.
    """
    while bad - good > tol_s:
        mid = 0.5 * (good + bad)
        res = solve(mid)
        solves.append(res)
        if res.feasible:
            good, best = mid, res
        else:
            bad = mid
    return good, best, solves
