"""Communication delay lines on the control grid (Eq. 11, Sec. 5.2-5.3).

A message is what a follower transmits at a control step. Delays are integer numbers of control
steps and are given per run, receiver and sender, ``(R, N, N)``, so that one global delay, a
random delay redrawn every period, or per-link delays all use the same line.
"""

from __future__ import annotations

import numpy as np


def delay_steps(tau_s: float, rate_hz: int) -> int:
    """Convert a delay in s to control steps, refusing delays that are off the grid.

    Parameters
    ----------
    tau_s : float
        Delay in s (non-negative, finite).
    rate_hz : int
        Control rate in Hz (control period ``1 / rate_hz``).

    Returns
    -------
    int
        ``tau_s * rate_hz`` as an integer.

    Raises
    ------
    ValueError
        If the delay is negative, not finite, or not a multiple of the control period.
    """
    if not np.isfinite(tau_s) or tau_s < 0:
        raise ValueError(f"delay must be finite and non-negative, got {tau_s}")
    steps = tau_s * rate_hz
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise ValueError(f"delay {tau_s} s is not a multiple of the control period 1/{rate_hz} s")
    return round(steps)


def random_delay_steps(
    rngs: list[np.random.Generator],
    min_s: float,
    max_s: float,
    period_steps: int,
    n_steps: int,
    rate_hz: int,
) -> np.ndarray:
    """Random delay uniform in ``[min_s, max_s]``, redrawn every period (Sec. 5.3, Fig. 18a).

    Each draw is rounded to the nearest control step (the grid has no finer delays).

    Parameters
    ----------
    rngs : list of numpy.random.Generator
        One generator per run.
    min_s, max_s : float
        Range of the delay in s.
    period_steps : int
        Steps between redraws.
    n_steps : int
        Number of control steps to cover.
    rate_hz : int
        Control rate in Hz.

    Returns
    -------
    numpy.ndarray
        ``(n_steps, R)`` integer delays in steps.
    """
    n_draws = -(-n_steps // period_steps)
    draws = np.stack([rng.uniform(min_s, max_s, size=n_draws) for rng in rngs], axis=1)
    steps = np.rint(draws * rate_hz).astype(np.int64)
    return np.repeat(steps, period_steps, axis=0)[:n_steps]


class DelayLine:
    """Ring buffer of transmitted messages that delivers each one a given number of steps later.

    Parameters
    ----------
    n_runs, n_agents, width : int
        Shape of one message batch ``(R, N, width)``.
    max_delay_steps : int
        Largest delay that will be read.
    prehistory : bool, optional
        If True, a read before the first message returns the first message (the constant
        initial function of a delay equation); otherwise it is marked unavailable.
    """

    def __init__(
        self,
        n_runs: int,
        n_agents: int,
        width: int,
        max_delay_steps: int,
        prehistory: bool = False,
    ) -> None:
        self._len = max_delay_steps + 1
        self._buf = np.zeros((self._len, n_runs, n_agents, width))
        self._runs = np.arange(n_runs)[:, None, None]
        self._senders = np.arange(n_agents)[None, None, :]
        self._prehistory = prehistory
        self._last = -1

    def push(self, k: int, message: np.ndarray) -> None:
        """Store the messages ``(R, N, width)`` sent at step ``k`` (steps must be consecutive)."""
        if k != self._last + 1:
            raise ValueError(f"messages must be pushed on consecutive steps: got {k}")
        self._buf[k % self._len] = message
        self._last = k

    def read(self, k: int, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Messages received at step ``k`` through links delayed by ``steps``.

        Parameters
        ----------
        k : int
            Current step (its messages must already be pushed).
        steps : numpy.ndarray
            Integer delays: ``(R,)`` one delay per run for every link, or ``(R, N, N)`` per
            link, receiver by sender.

        Returns
        -------
        values : numpy.ndarray
            ``(R, N, width)`` for per-run delays: ``values[r, j]`` is what sender ``j`` sent at
            ``k - steps[r]``; ``(R, N, N, width)`` for per-link delays, ``values[r, i, j]``
            being what ``j`` sent at ``k - steps[r, i, j]``.
        available : numpy.ndarray
            Bool, shaped like ``steps``: False where that message was never sent
            (``k - steps < 0``).
        """
        if steps.shape == (1,):  # one run (the JSBSim plant): scalar indexing
            delay = int(steps[0])
            if not 0 <= delay < self._len:
                raise ValueError(f"delay outside [0, {self._len - 1}] steps")
            src = k - delay
            available = np.array([src >= 0 or self._prehistory])
            return self._buf[max(src, 0) % self._len].copy(), available
        if steps.min() < 0 or steps.max() >= self._len:
            raise ValueError(f"delay outside [0, {self._len - 1}] steps")
        src = k - steps
        if self._prehistory:
            src = np.maximum(src, 0)
            available = np.ones(steps.shape, dtype=bool)
        else:
            available = src >= 0
        if steps.ndim == 1:
            values = self._buf[src % self._len, self._runs[:, 0, 0]]
        else:
            values = self._buf[src % self._len, self._runs, self._senders]
        return values, available
