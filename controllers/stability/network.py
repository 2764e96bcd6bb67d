r"""Spectral radii of the sampled observer (Eq. 5-7) and of the loop over an imperfect network."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm
from wingman.controllers.model import axis_matrices
from wingman.controllers.stability.loop import ClosedLoop
from wingman.controllers.stability.sampled import (
    delayed_recursion_spectral_radius,
    discrete_axis_model,
)
from wingman.controllers.topology import Topology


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
