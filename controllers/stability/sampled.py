r"""The loop as simulated: sampled, zero-order hold, integer-step delay.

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
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import expm
from scipy.sparse.linalg import eigs
from wingman.controllers.stability.exact import exact_delay_margin
from wingman.controllers.stability.loop import ClosedLoop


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
