"""Distributed leader-state observer of Eq. 5-7 (stability in Appendix B).

Each follower runs ``xhat_0i' = A xhat_0i + K_c [sum_j a*_ij (xhat_0j - xhat_0i)
+ g_i (x_0 - xhat_0i)]`` where ``K_c`` is the correction gain: the canonical scalar design
``K_c = c K_eps I`` on the full state (the paper's ``K_eps = 10``), or the Appendix B LQR design
``K_c = c B K_eps`` with ``K_eps = R^-1 B^T P`` from the ARE (Eq. A10-A11) and
``c >= 1 / (2 min Re lambda(L + G))`` (Eq. A13).
The gains are isotropic over the axes, so everything runs per axis on 2x2 blocks.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm
from wingman.controllers.model import axis_matrices
from wingman.controllers.topology import Topology


def scalar_correction(gain: float) -> np.ndarray:
    """Per-axis correction ``K_c = (c K_eps) I2`` of the canonical design (Eq. 7, Sec. 5).

    Parameters
    ----------
    gain : float
        The product ``c K_eps`` (10 in Sec. 5).

    Returns
    -------
    numpy.ndarray
        2x2 correction gain acting on the per-axis ``(p, v)`` error.
    """
    return gain * np.eye(2)


def lqr_correction(
    topology: Topology,
    q_position: float,
    q_velocity: float,
    r: float,
    c_factor: float = 1.0,
) -> tuple[np.ndarray, float]:
    """Per-axis correction ``K_c = c b K_eps`` of the Appendix B LQR design (Eq. A10-A13).

    Parameters
    ----------
    topology : Topology
        Communication graph; its ``L + G`` sets the coupling gain ``c``.
    q_position, q_velocity : float
        Diagonal state weights of the ARE (Eq. A10), per axis.
    r : float
        Input weight of the ARE.
    c_factor : float, optional
        ``c = c_factor / (2 min Re lambda(L + G))``; Eq. A13 needs ``c_factor >= 1``.

    Returns
    -------
    tuple of (numpy.ndarray, float)
        The 2x2 correction gain and the coupling gain ``c`` used.
    """
    import control  # python-control is slow to import; only the LQR design needs it

    a2, b2 = axis_matrices()
    k_eps, _, _ = control.lqr(a2, b2, np.diag([q_position, q_velocity]), np.array([[r]]))
    alpha_min = float(np.min(np.linalg.eigvals(topology.observer_matrix()).real))
    c = c_factor / (2.0 * alpha_min)
    return c * b2 @ np.asarray(k_eps), c


class DiscreteObserver:
    """Exact discretisation of the observer network of Eq. 5-7 on the control grid.

    The observers and the leader are stacked per axis, ``z = [xhat_01 .. xhat_0N, x_0]``, and
    ``z' = A_z z`` is integrated exactly over one step: the leader moves as ``x_0' = A x_0``
    between samples (exact for the ideal leader, and a first-order-accurate hold otherwise).

    Parameters
    ----------
    topology : Topology
        The graph (``a*_ij`` are the follower links of Lambda; pinning ``g_i`` plus leader links).
    correction : numpy.ndarray
        2x2 per-axis correction gain ``K_c``.
    dt_s : float
        Control period in s.
    require_tree : bool, optional
        Refuse a graph without a spanning tree rooted at the leader (Lemma A1). A switching
        schedule may pass through such a graph; the followers it cuts off then keep predicting
        the leader with their last estimate.
    known_input : bool, optional
        The manoeuvre model: each observer adds the leader's planned acceleration ``a_0`` to
        its model, ``xhat_0i' = A xhat_0i + B a_0 + ...``; otherwise it keeps ``x_0' = A x_0``
        (the paper's constant velocity). Either way a given ``a_0`` moves the leader within
        the step, which makes the step exact for a manoeuvring ideal leader.
    """

    def __init__(
        self,
        topology: Topology,
        correction: np.ndarray,
        dt_s: float,
        require_tree: bool = True,
        known_input: bool = False,
    ) -> None:
        if require_tree:
            topology.require_spanning_tree()
        n = topology.n_followers
        a2, _ = axis_matrices()
        h = topology.observer_matrix()
        pin = topology.pinning + topology.leader_links
        a_z = np.zeros((2 * n + 2, 2 * n + 2))
        a_z[: 2 * n, : 2 * n] = np.kron(np.eye(n), a2) - np.kron(h, correction)
        a_z[: 2 * n, 2 * n :] = np.kron(pin[:, None], correction)
        a_z[2 * n :, 2 * n :] = a2
        # kron(., I3) maps the per-axis (agent, p|v) ordering onto [p(3), v(3)] per agent.
        phi = np.kron(expm(a_z * dt_s), np.eye(3))
        # the response to an acceleration a_0 held over the step: leader, and observers if known
        aug = np.zeros((2 * n + 3, 2 * n + 3))
        aug[: 2 * n + 2, : 2 * n + 2] = a_z
        aug[2 * n + 1, -1] = 1.0
        if known_input:
            aug[1 : 2 * n : 2, -1] = 1.0
        gamma = expm(aug * dt_s)[: 2 * n, -1:]
        self._gamma_t = np.ascontiguousarray(np.kron(gamma, np.eye(3)).T)
        self._n = n
        self._phi_hat_t = np.ascontiguousarray(phi[: 6 * n, : 6 * n].T)
        self._phi_leader_t = np.ascontiguousarray(phi[: 6 * n, 6 * n :].T)

    def step(self, xhat: np.ndarray, x0: np.ndarray, a0: np.ndarray | None = None) -> np.ndarray:
        """Advance every observer one control period (Eq. 5 with Eq. 7).

        Parameters
        ----------
        xhat : numpy.ndarray
            ``(R, N, 6)`` current estimates of the leader state, one per follower and run.
        x0 : numpy.ndarray
            ``(R, 6)`` leader state at the start of the step.
        a0 : numpy.ndarray, optional
            ``(R, 3)`` the leader's planned acceleration over the step (m/s^2).

        Returns
        -------
        numpy.ndarray
            ``(R, N, 6)`` estimates one step later.
        """
        runs = xhat.shape[0]
        # One (1 x 6N) product per run, so a run's result does not depend on the batch size
        # (a single (R x 6N) product switches BLAS kernels between R = 1 and R > 1).
        nxt = xhat.reshape(runs, 1, 6 * self._n) @ self._phi_hat_t
        nxt += x0[:, None, :] @ self._phi_leader_t
        if a0 is not None:
            nxt += a0[:, None, :] @ self._gamma_t
        return nxt.reshape(runs, self._n, 6)


class DelayedObserver:
    """The observer of Eq. 5-7 fed by delayed, possibly missing, messages.

    The paper's observers exchange their estimates without delay (:class:`DiscreteObserver`).
    Here each follower uses the estimates ``xhat_0j`` its neighbours sent, as old as the
    network made them, and the leader's state through its pinning link as late:
    ``xhat_0i' = (A - d_i K_c) xhat_0i + K_c (sum_j a*_ij y_j + g_i y_0)``, with ``y`` the
    messages held over the control period and ``d_i = sum_j a*_ij + g_i`` summed over the links
    that have a message (a dropped neighbour leaves the sum). The step is exact for held inputs
    (zero-order hold): ``xhat(k+1) = Phi(d_i) xhat(k) + Gamma(d_i) (...)``; the uncompensated
    age of each message is the observer's error, about ``V tau`` per hop for a leader at speed
    ``V``.

    Parameters
    ----------
    topology : Topology
        The graph (``a*_ij``, pinning plus leader links).
    correction : numpy.ndarray
        2x2 per-axis correction gain ``K_c``.
    dt_s : float
        Control period in s.
    known_input : bool, optional
        The manoeuvre model, as in :class:`DiscreteObserver`.
    """

    def __init__(
        self, topology: Topology, correction: np.ndarray, dt_s: float, known_input: bool = False
    ) -> None:
        topology.require_spanning_tree()
        self._known = known_input
        self._a = topology.follower_adjacency
        self._g = topology.pinning + topology.leader_links
        self._k, self._dt = correction, dt_s
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def _matrices(self, degree: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Phi, Gamma, Gamma_a)`` for a degree, as maps on ``[p(3), v(3)]`` (and ``a(3)``)."""
        if degree not in self._cache:
            a2, _ = axis_matrices()
            m = np.zeros((4, 4))
            m[:2, :2] = a2 - degree * self._k
            m[:2, 2:] = self._k
            e = expm(m * self._dt)  # [[Phi, Gamma], [0, I]] for an input held over the step
            m_a = np.zeros((3, 3))  # and for the known leader acceleration (manoeuvre model)
            m_a[:2, :2], m_a[1, 2] = m[:2, :2], 1.0
            e_a = expm(m_a * self._dt)
            self._cache[degree] = (
                np.kron(e[:2, :2], np.eye(3)),
                np.kron(e[:2, 2:], np.eye(3)),
                np.kron(e_a[:2, 2:], np.eye(3)),
            )
        return self._cache[degree]

    def step(
        self,
        xhat: np.ndarray,
        neighbours: np.ndarray,
        heard: np.ndarray,
        leader: np.ndarray,
        leader_heard: np.ndarray,
        a0: np.ndarray | None = None,
    ) -> np.ndarray:
        """Advance every observer one control period.

        Parameters
        ----------
        xhat : numpy.ndarray
            ``(R, N, 6)`` current estimates.
        neighbours : numpy.ndarray
            ``(R, N, N, 6)`` the estimates each follower holds from each other one.
        heard : numpy.ndarray
            ``(R, N, N)`` bool: which of them are available.
        leader : numpy.ndarray
            ``(R, N, 6)`` the leader's state as each follower holds it (delayed).
        leader_heard : numpy.ndarray
            ``(R, N)`` bool: whether that is available.

        Returns
        -------
        numpy.ndarray
            ``(R, N, 6)`` estimates one step later.
        """
        w = np.where(heard, self._a[None], 0.0)
        g = np.where(leader_heard, self._g[None], 0.0)
        drive = np.einsum("rij,rijc->ric", w, neighbours) + g[..., None] * leader
        degree = w.sum(axis=-1) + g
        out = np.empty_like(xhat)
        for d in np.unique(degree):
            phi, gamma, gamma_a = self._matrices(float(d))
            sel = degree == d
            out[sel] = xhat[sel] @ phi.T + drive[sel] @ gamma.T
            if self._known and a0 is not None:
                out[sel] += np.broadcast_to(a0[:, None, :], xhat.shape)[sel] @ gamma_a.T
        return out
