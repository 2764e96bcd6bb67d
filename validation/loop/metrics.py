"""Metrics of Sec. 5.2: IAE/ITAE (Table 4), max and absolute errors (Figs 12-13), convergence.

All metrics work on ``sigma_i = x_i - x_0 - f_i`` (Eq. 10), the error against the true leader,
on the run's own time grid (trapezoidal rule). The scalar metrics are computed by
:class:`SummaryAccumulator`, which takes the time series in consecutive chunks: the simulation
loop feeds it directly for large batches (nothing recorded), and :func:`summary` feeds it a
whole recorded :class:`~validation.loop.simulate.Run`, so both paths share one implementation.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from validation.loop.simulate import Run

AXES = ("x", "y", "z")
EXACT_START_TOL = 1e-6  # observer error (mixed m, m/s) treated as exact round-off


class SummaryAccumulator:
    """Scalar metrics of ``R`` runs, fed with consecutive time chunks.

    Parameters
    ----------
    n_runs : int
        Number of runs ``R`` in every chunk.
    settling_fraction : float
        Settling band as a fraction of the largest initial position error.
    observer_fraction : float
        Observer band as a fraction of each follower's initial ``|e_i|``; a follower whose
        observer starts exact is held to ``EXACT_START_TOL`` instead.
    horizon_samples : int, optional
        IAE, ITAE, the final and the maximum error cover the first this many samples (the
        scenario's horizon); settling and observer times use every sample a run has.
    """

    def __init__(
        self,
        n_runs: int,
        settling_fraction: float,
        observer_fraction: float,
        horizon_samples: int | None = None,
    ) -> None:
        self._fractions = (settling_fraction, observer_fraction)
        self._horizon = horizon_samples
        self._iae = np.zeros((n_runs, 3))
        self._itae = np.zeros((n_runs, 3))
        self._max = np.zeros(n_runs)
        self._prev: tuple[float, np.ndarray] | None = None
        self._bands: tuple[np.ndarray, np.ndarray] | None = None
        self._times: list[np.ndarray] = []
        self._last_out = [np.full(n_runs, -1), np.full(n_runs, -1)]
        self._last_valid = np.full(n_runs, -1)
        self._count = 0
        self._final = np.zeros(n_runs)

    def update(
        self,
        t_s: np.ndarray,
        sigma: np.ndarray,
        observer_error: np.ndarray,
        valid: np.ndarray | None = None,
    ) -> None:
        """Add samples ``t_s (k,)``, ``sigma (k, R, N, 6)``, ``|e_i|`` as ``(k, R, N)``.

        ``valid (k, R)`` marks the samples each run still has: a run that failed has none
        after its failure (the mask is a prefix in time), and they count nowhere.
        """
        if valid is None:
            valid = np.ones(sigma.shape[:2], dtype=bool)
        with np.errstate(over="ignore", invalid="ignore"):  # a diverged run ends at inf, not NaN
            self._update(t_s, sigma, observer_error, valid)

    def _update(self, t_s, sigma, observer_error, valid) -> None:
        idx = self._count + np.arange(t_s.size)[:, None]
        every = valid
        if self._horizon is not None:
            valid = valid & (idx < self._horizon)
        abs_pos = np.where(valid[..., None], np.abs(sigma[..., :3]).sum(axis=2), 0.0)
        t, ok = t_s, valid
        if self._prev is not None:
            t = np.concatenate([[self._prev[0]], t_s])
            abs_pos = np.concatenate([self._prev[1][None], abs_pos])
            ok = np.concatenate([self._prev[2][None], valid])
        if t.size > 1:
            # trapezoids between consecutive samples that the run still has (validity is a prefix)
            seg = (0.5 * (abs_pos[1:] + abs_pos[:-1]) * np.diff(t)[:, None, None]) * ok[1:, :, None]
            self._iae += seg.sum(axis=0)
            tw = abs_pos * t[:, None, None]
            segt = (0.5 * (tw[1:] + tw[:-1]) * np.diff(t)[:, None, None]) * ok[1:, :, None]
            self._itae += segt.sum(axis=0)
        self._prev = (float(t[-1]), abs_pos[-1], ok[-1])
        pos = sigma[..., :3]
        pos_all = np.where(every[..., None], np.einsum("krni,krni->krn", pos, pos), 0.0)
        pos_sq = np.where(valid[..., None], pos_all, 0.0)
        obs = np.where(every[..., None], observer_error, 0.0)
        if self._bands is None:
            self._bands = (
                (self._fractions[0] ** 2) * pos_all[0].max(axis=-1),
                np.maximum(self._fractions[1] * obs[0], EXACT_START_TOL),
            )
        outside = (
            np.any(pos_all > self._bands[0][:, None], axis=-1),
            np.any(obs > self._bands[1], axis=-1),
        )
        for j, out in enumerate(outside):
            self._last_out[j] = np.maximum(self._last_out[j], np.where(out, idx, -1).max(axis=0))
        self._last_valid = np.maximum(self._last_valid, np.where(every, idx, -1).max(axis=0))
        self._max = np.maximum(self._max, np.sqrt(pos_sq.max(axis=(0, 2))))
        last = np.where(valid, np.arange(t_s.size)[:, None], -1).max(axis=0)  # (R,)
        has = last >= 0
        runs = np.flatnonzero(has)
        self._final[runs] = np.sqrt(pos_sq[last[runs], runs].max(axis=-1))
        self._times.append(t_s)
        self._count += t_s.size

    def _entry_time(self, t: np.ndarray, last_out: int, last_valid: int) -> float | None:
        if last_out >= last_valid:
            return None
        return float(t[last_out + 1])

    def results(self) -> list[dict]:
        """One JSON-ready dict per run: IAE, ITAE, settling, observer time, final and max error."""
        t = np.concatenate(self._times)
        return [
            {
                "iae": dict(zip(AXES, map(float, self._iae[r]), strict=True)),
                "itae": dict(zip(AXES, map(float, self._itae[r]), strict=True)),
                "observer_convergence_s": self._entry_time(
                    t, self._last_out[1][r], self._last_valid[r]
                ),
                "settling_time_s": self._entry_time(t, self._last_out[0][r], self._last_valid[r]),
                "final_error_m": float(self._final[r]),
                "max_error_m": float(self._max[r]),
            }
            for r in range(self._iae.shape[0])
        ]


def observer_error(run: Run) -> np.ndarray:
    """``(K+1, N)`` observer error norm ``|e_i| = |xhat_0i - x_0|`` (Eq. 6)."""
    return np.linalg.norm(run.xhat - run.x0[:, None, :], axis=-1)


def summary(run: Run, settling_fraction: float = 0.02, observer_fraction: float = 0.01) -> dict:
    """Compute the scalar metrics of a recorded run (see :class:`SummaryAccumulator`).

    IAE, ITAE, final and maximum error cover the run's horizon; the settling and observer
    times, and the criterion's verdict (``criterion``, when the run has one), the whole run.
    """
    horizon = int(np.searchsorted(run.t_s, run.horizon_s + 1e-9, side="right"))
    acc = SummaryAccumulator(1, settling_fraction, observer_fraction, horizon)
    acc.update(run.t_s, run.sigma[:, None], observer_error(run)[:, None])
    out = acc.results()[0]
    if run.verdict is not None:
        out["criterion"] = run.verdict.as_dict()
    return out


def iae(run: Run) -> dict[str, float]:
    """IAE ``= sum_i int |sigma_il| dt`` per position axis, summed over followers (Table 4)."""
    return summary(run)["iae"]


def itae(run: Run) -> dict[str, float]:
    """ITAE ``= sum_i int t |sigma_il| dt`` per position axis, summed over followers (Table 4)."""
    return summary(run)["itae"]


def observer_convergence_s(run: Run, fraction: float = 0.01) -> float | None:
    """Time until every follower's ``|e_i|`` stays below ``fraction |e_i(0)|`` (Fig. 11)."""
    return summary(run, observer_fraction=fraction)["observer_convergence_s"]


def settling_time_s(run: Run, fraction: float = 0.02) -> float | None:
    """Time after which every position error stays within ``fraction`` of the largest start."""
    return summary(run, settling_fraction=fraction)["settling_time_s"]


def final_error_m(run: Run) -> float:
    """Max over followers of the position error norm at the end of the run, in m."""
    return summary(run)["final_error_m"]


def position_error_norm(run: Run) -> np.ndarray:
    """``(K+1, N)`` position error norm ``||sigma_i,p||`` of each follower, in m."""
    return np.linalg.norm(run.sigma[..., :3], axis=-1)


def max_error(run: Run) -> np.ndarray:
    """Fig. 12 max error: ``max_i |sigma_il|`` per state ``l``, ``(K+1, 6)``."""
    return np.abs(run.sigma).max(axis=1)


def absolute_error(run: Run) -> np.ndarray:
    """Fig. 13 absolute error: ``max_i sigma_il - min_i sigma_il`` per state, ``(K+1, 6)``.

    The extremes run over the five UAVs of the paper, the leader included (its sigma is 0).
    """
    sigma = run.sigma
    both = np.concatenate([np.zeros_like(sigma[:, :1]), sigma], axis=1)
    return both.max(axis=1) - both.min(axis=1)
