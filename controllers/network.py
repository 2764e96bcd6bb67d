"""The communication network the formation runs on: broadcast, latency, loss, timeouts, switching.

The paper assumes every follower receives every neighbour's error each control step, late by
one delay. Here each follower broadcasts its message every ``broadcast_steps``; on every link
(receiver ``i``, sender ``j``) a message is lost or arrives after its own latency (the
scenario's delay for that step and link, plus a per-message jitter). A follower's own error
reaches its law every step, as late as the scenario's delay (the paper's processing delay),
never lost. A receiver
keeps the newest message per sender: one that arrives after a newer one from the same sender is
discarded, so no reordering reaches the law. A neighbour whose newest message is older than
``timeout_steps``, or whose link is absent from the graph in effect, is unavailable: the law
drops it (see :class:`controllers.laws.CoupledLaw`). Every random draw comes from the run's
generator, so the same seed gives the same losses.

Loss per link: Bernoulli with probability ``p``, or the two-state Gilbert-Elliott chain (Gilbert,
Bell Syst. Tech. J. 39 (1960) 1253; Elliott, ibid. 42 (1963) 1977): the link moves between a
good and a bad state at each message (``P(good -> bad)``, ``P(bad -> good)``) and loses the
message with the state's loss rate; bad spells last ``1 / P(bad -> good)`` messages on average.
Random link failures (a two-state Markov chain per link, stepped each control period) and a
schedule of graphs make the graph switch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LossModel:
    """Per-link message loss: ``none``, ``bernoulli`` or ``gilbert_elliott``."""

    kind: str = "none"
    probability: float = 0.0
    good_to_bad: float = 0.0
    bad_to_good: float = 1.0
    loss_good: float = 0.0
    loss_bad: float = 1.0


class LinkLoss:
    """Draws which messages each link loses, per run (``R``) and link (``N x N``)."""

    def __init__(self, model: LossModel, rngs: list[np.random.Generator], n: int) -> None:
        self._m, self._rngs, self._n = model, rngs, n
        self._bad = np.zeros((len(rngs), n, n), dtype=bool)

    def lost(self) -> np.ndarray:
        """``(R, N, N)`` bool: the messages of this broadcast that are lost."""
        m, shape = self._m, (self._n, self._n)
        if m.kind == "none":
            return np.zeros((len(self._rngs), *shape), dtype=bool)
        u = np.stack([rng.random(shape) for rng in self._rngs])
        if m.kind == "bernoulli":
            return u < m.probability
        flip = np.stack([rng.random(shape) for rng in self._rngs])
        self._bad = np.where(self._bad, flip >= m.bad_to_good, flip < m.good_to_bad)
        return u < np.where(self._bad, m.loss_bad, m.loss_good)


class Network:
    """Message ages at the receivers, step by step.

    Parameters
    ----------
    base_steps : numpy.ndarray
        ``(K+1, R)`` the scenario's delay in control steps at each step (fixed or random).
    link_extra_steps : numpy.ndarray
        ``(N, N)`` extra latency per link (receiver, sender), in steps.
    broadcast_steps : int
        Steps between two broadcasts of a follower (1: every control step).
    jitter_steps : int
        Each message's latency gets an extra uniform ``0..jitter_steps``.
    loss : LossModel
        Message loss per link (the own link never loses).
    timeout_steps : int
        A neighbour heard last longer ago than this is unavailable (0: never).
    graphs : list of (int, numpy.ndarray)
        ``(start step, (N, N) bool links)`` of the graphs in effect, sorted by start.
    link_failure : tuple of float or None
        ``(P(up -> down), P(down -> up))`` per control step of each link, or None.
    rngs : list of numpy.random.Generator
        One generator per run.
    """

    def __init__(
        self,
        base_steps: np.ndarray,
        link_extra_steps: np.ndarray,
        broadcast_steps: int,
        jitter_steps: int,
        loss: LossModel,
        timeout_steps: int,
        graphs: list[tuple[int, np.ndarray]],
        link_failure: tuple[float, float] | None,
        rngs: list[np.random.Generator],
    ) -> None:
        runs = base_steps.shape[1]
        n = link_extra_steps.shape[0]
        self._base, self._extra = base_steps, link_extra_steps
        self._every, self._jitter, self._timeout = broadcast_steps, jitter_steps, timeout_steps
        self._graphs, self._failure, self._rngs = graphs, link_failure, rngs
        self._loss = LinkLoss(loss, rngs, n)
        self._own = np.eye(n, dtype=bool)
        longest = int(base_steps.max() + link_extra_steps.max() + jitter_steps) + 1
        self._slots = longest + 1
        self._arriving = np.full((self._slots, runs, n, n), -1, dtype=np.int64)
        self._newest = np.full((runs, n, n), -1, dtype=np.int64)
        self._down = np.zeros((runs, n, n), dtype=bool)
        self.sent = 0
        self.lost_count = 0

    def graph(self, k: int) -> np.ndarray:
        """``(N, N)`` bool: the links of the graph in effect at step ``k`` (own links included)."""
        links = self._graphs[0][1]
        for start, g in self._graphs:
            if start <= k:
                links = g
        return links | self._own

    def step(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Send (on a broadcast step) and deliver; returns ``(ages (R,N,N), available)``.

        ``ages`` are in control steps (0 where nothing is held); ``available`` is False where
        no message has arrived, the newest is older than the timeout, or the link is not in the
        graph (or has failed).
        """
        runs, n = self._newest.shape[:2]
        if self._failure is not None:
            p_down, p_up = self._failure
            u = np.stack([rng.random((n, n)) for rng in self._rngs])
            self._down = np.where(self._down, u >= p_up, u < p_down) & ~self._own
        if k % self._every == 0:
            lost = self._loss.lost() & ~self._own
            self.sent += lost.size - runs * n
            self.lost_count += int(lost.sum())
            latency = self._base[k][:, None, None] + self._extra[None]
            if self._jitter:
                latency = latency + np.stack(
                    [rng.integers(0, self._jitter + 1, (n, n)) for rng in self._rngs]
                )
            slot = (k + latency) % self._slots
            r, i, j = np.nonzero(~lost)
            np.maximum.at(self._arriving, (slot[r, i, j], r, i, j), k)
        here = k % self._slots
        np.maximum(self._newest, self._arriving[here], out=self._newest)
        self._arriving[here] = -1
        idx = np.arange(n)  # a follower holds its own error every step, as late as the delay
        self._newest[:, idx, idx] = (k - self._base[k])[:, None]
        ages = k - self._newest
        available = (self._newest >= 0) & self.graph(k)[None] & ~self._down
        if self._timeout:
            available &= ages <= self._timeout
        return np.where(self._newest >= 0, ages, 0), available


def spanning_tree_over_dwells(
    graphs: list[tuple[float, np.ndarray, np.ndarray]], horizon_s: float
) -> list[dict]:
    """For each dwell interval of a schedule, whether the union graph reaches every follower.

    Parameters
    ----------
    graphs : list of (float, numpy.ndarray, numpy.ndarray)
        ``(start_s, (N+1, N+1) Lambda, (N,) pinning)`` sorted by start; a graph is in effect
        from its start to the next one's (the last one to ``horizon_s``).
    horizon_s : float
        End of the last interval.

    Returns
    -------
    list of dict
        One entry per interval: ``start_s``, ``end_s`` and ``spanning_tree`` (bool, rooted at
        the leader, Lemma A1) with the followers it cannot reach.
    """
    from wingman.controllers.topology import Topology

    out = []
    for idx, (start, adj, pin) in enumerate(graphs):
        end = graphs[idx + 1][0] if idx + 1 < len(graphs) else horizon_s
        missing = Topology(adj, pin).unreachable_followers()
        out.append(
            {
                "start_s": start,
                "end_s": end,
                "spanning_tree": not missing,
                "unreachable": [f"UAV{m}" for m in missing],
            }
        )
    return out
