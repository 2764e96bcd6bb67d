"""Communication graph of the formation (Sec. 5, Lemma A1, Appendices B-C).

Nodes are numbered as in the paper's Lambda: node 0 is the leader UAV0 (a pure reference),
nodes 1..N are the followers UAV1..UAVN. ``adjacency[i, j] > 0`` means node ``i`` receives
from node ``j`` (row = receiver, column = sender). The leader's own row is ignored: the leader
flies its reference and listens to nobody.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

CouplingForm = Literal["plus_laplacian", "minus_laplacian", "plus_adjacency", "minus_adjacency"]
COUPLING_FORMS: tuple[str, ...] = (
    "plus_laplacian",
    "minus_laplacian",
    "plus_adjacency",
    "minus_adjacency",
)


class TopologyError(ValueError):
    """A graph that the observer or the controller cannot use (bad shape, no spanning tree)."""


@dataclass(frozen=True)
class Topology:
    """Directed communication graph with leader pinning.

    Parameters
    ----------
    adjacency : numpy.ndarray
        ``(N+1, N+1)`` Lambda of Sec. 5, leader first; entries are non-negative link weights.
    pinning : numpy.ndarray
        ``(N,)`` the ``g_i`` of Eq. 7 for the followers (1 when follower ``i`` sees the leader).
    """

    adjacency: np.ndarray
    pinning: np.ndarray

    def __post_init__(self) -> None:
        adj = np.asarray(self.adjacency, dtype=float)
        pin = np.asarray(self.pinning, dtype=float)
        if adj.ndim != 2 or adj.shape[0] != adj.shape[1]:
            raise TopologyError(f"adjacency must be a square matrix, got shape {adj.shape}")
        if adj.shape[0] < 2:
            raise TopologyError("adjacency needs the leader and at least one follower")
        if pin.shape != (adj.shape[0] - 1,):
            raise TopologyError(
                f"pinning needs one entry per follower ({adj.shape[0] - 1}), got {pin.shape}"
            )
        if not (np.all(np.isfinite(adj)) and np.all(adj >= 0)):
            raise TopologyError("adjacency entries must be finite and non-negative")
        if not (np.all(np.isfinite(pin)) and np.all(pin >= 0)):
            raise TopologyError("pinning entries must be finite and non-negative")
        object.__setattr__(self, "adjacency", adj)
        object.__setattr__(self, "pinning", pin)

    @property
    def n_followers(self) -> int:
        """Number of followers N."""
        return self.adjacency.shape[0] - 1

    @property
    def follower_adjacency(self) -> np.ndarray:
        """``(N, N)`` follower-to-follower block of Lambda (self-loops dropped)."""
        a = self.adjacency[1:, 1:].copy()
        np.fill_diagonal(a, 0.0)
        return a

    @property
    def leader_links(self) -> np.ndarray:
        """``(N,)`` weight of each follower's link from the leader in Lambda (column 0)."""
        return self.adjacency[1:, 0].copy()

    def laplacian(self) -> np.ndarray:
        """Return the controller Laplacian L of Lambda; a leader link adds to the degree (Eq. 11).

        Returns
        -------
        numpy.ndarray
            ``(N, N)`` ``L = D - A_f`` with ``D_ii = sum_j Lambda_ij`` over all senders
            (leader included, since ``rho_0 = 0`` is the leader's coupling partner).
        """
        a_f = self.follower_adjacency
        degree = a_f.sum(axis=1) + self.leader_links
        return np.diag(degree) - a_f

    def observer_matrix(self) -> np.ndarray:
        """``L_obs + G`` of Appendix B (Eq. A7): follower Laplacian plus leader pinning.

        A Lambda link from the leader counts as pinning, added to ``g_i``.

        Returns
        -------
        numpy.ndarray
            ``(N, N)`` matrix whose eigenvalues have positive real parts iff every follower is
            reached from the leader (Lemma A1).
        """
        a_f = self.follower_adjacency
        lap = np.diag(a_f.sum(axis=1)) - a_f
        return lap + np.diag(self.pinning + self.leader_links)

    def unreachable_followers(self) -> list[int]:
        """Followers (1-based node numbers) not reached from the leader (Lemma A1).

        Returns
        -------
        list of int
            Empty when the graph has a spanning tree rooted at the leader.
        """
        n = self.n_followers
        reached = set(np.flatnonzero(self.pinning + self.leader_links > 0).tolist())
        frontier = list(reached)
        a_f = self.follower_adjacency
        while frontier:
            sender = frontier.pop()
            for receiver in np.flatnonzero(a_f[:, sender] > 0).tolist():
                if receiver not in reached:
                    reached.add(receiver)
                    frontier.append(receiver)
        return [i + 1 for i in range(n) if i not in reached]

    def hops(self) -> np.ndarray:
        """``(N,)`` hops from the leader to each follower along Lambda's links (inf: none).

        A follower pinned to the leader (or with a Lambda link from it) is 1 hop away; one that
        hears only followers is one more than the nearest of them (breadth-first search).
        """
        n = self.n_followers
        hop = np.full(n, np.inf)
        frontier = list(np.flatnonzero(self.pinning + self.leader_links > 0))
        hop[frontier] = 1
        a_f = self.follower_adjacency
        while frontier:
            nxt = []
            for sender in frontier:
                for receiver in np.flatnonzero(a_f[:, sender] > 0):
                    if hop[receiver] == np.inf:
                        hop[receiver] = hop[sender] + 1
                        nxt.append(receiver)
            frontier = nxt
        return hop

    def require_spanning_tree(self) -> None:
        """Raise :class:`TopologyError` naming the followers the leader cannot reach (Lemma A1)."""
        missing = self.unreachable_followers()
        if missing:
            names = ", ".join(f"UAV{k}" for k in missing)
            raise TopologyError(
                f"no spanning tree rooted at the leader: {names} cannot obtain the leader state"
            )

    def coupling_matrix(
        self, feedback_gains: np.ndarray, coupling_gain: float, form: CouplingForm
    ) -> np.ndarray:
        """``Pi`` of Eq. 13 / Appendix C, so that ``u = -(Pi kron F) rho(t - tau)``.

        Parameters
        ----------
        feedback_gains : numpy.ndarray
            ``(N,)`` the ``K_i^u`` (Theta = diag of them).
        coupling_gain : float
            The coupling weight ``a`` of Eq. 11.
        form : str
            ``plus_laplacian`` (canonical, ``Theta + a L``), ``minus_laplacian``,
            ``plus_adjacency`` (``Theta + a Lambda``) or ``minus_adjacency``.

        Returns
        -------
        numpy.ndarray
            ``(N, N)`` coupling matrix Pi.
        """
        theta = np.diag(np.asarray(feedback_gains, dtype=float))
        if theta.shape != (self.n_followers, self.n_followers):
            raise TopologyError(
                f"need {self.n_followers} feedback gains, got {np.size(feedback_gains)}"
            )
        coupling = {
            "plus_laplacian": self.laplacian(),
            "minus_laplacian": -self.laplacian(),
            "plus_adjacency": self.follower_adjacency,
            "minus_adjacency": -self.follower_adjacency,
        }
        if form not in coupling:
            raise TopologyError(f"unknown coupling form {form!r}; choose one of {COUPLING_FORMS}")
        return theta + coupling_gain * coupling[form]
