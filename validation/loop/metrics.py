"""Metrics of Sec. 5.2: IAE/ITAE (Table 4), max and absolute errors (Figs 12-13), convergence.

All metrics work on ``sigma_i = x_i - x_0 - f_i`` (Eq. 10), the error against the true leader,
on the run's own time grid (trapezoidal rule). The scalar metrics are computed by
:class:`SummaryAccumulator`, which takes the time series in consecutive chunks: the simulation
loop feeds it directly for large batches (nothing recorded), and :func:`summary` feeds it a
whole recorded :class:`~validation.loop.simulate.Run`, so both paths share one implementation.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from wingman.validation.loop.simulate import Run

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
    out = diverged(acc.results()[0], run.failure)
    if run.verdict is not None:
        out["criterion"] = run.verdict.as_dict()
    return out


def diverged(result: dict, failure: dict | None) -> dict:
    """A numerically diverged run (failure reason ``nan``) has no final or largest error (NaN)."""
    if failure and failure.get("reason") == "nan":
        return {**result, "final_error_m": math.nan, "max_error_m": math.nan}
    return result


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


def min_separation(positions_m: np.ndarray, t_s: np.ndarray) -> dict:
    """Smallest distance between any two aircraft, which pair and when.

    Parameters
    ----------
    positions_m : numpy.ndarray
        ``(K, M, 3)`` positions of all M aircraft, the leader first (``UAV0``).
    t_s : numpy.ndarray
        ``(K,)`` times.

    Returns
    -------
    dict
        ``min_separation_m``, ``pair`` (``["UAV1", "UAV3"]``) and ``time_s``.
    """
    m = positions_m.shape[1]
    i, j = np.triu_indices(m, k=1)
    d = np.linalg.norm(positions_m[:, i] - positions_m[:, j], axis=-1)  # (K, pairs)
    k, p = np.unravel_index(int(np.argmin(d)), d.shape)
    return {
        "min_separation_m": float(d[k, p]),
        "pair": [f"UAV{i[p]}", f"UAV{j[p]}"],
        "time_s": float(t_s[k]),
    }


def wake_time_s(
    positions_m: np.ndarray,
    velocities_mps: np.ndarray,
    dt_s: float,
    span_m: float,
    length_spans: float,
    lateral_spans: float,
    below_spans: float,
    above_spans: float,
) -> dict:
    """Time each aircraft spends in another's wake zone (behind it, close to its path).

    The zone of aircraft j: along-track distance behind j in ``(0, length_spans]``, horizontal
    cross-track offset within ``lateral_spans``, height from ``below_spans`` below to
    ``above_spans`` above (all in spans of ``span_m``), in j's horizontal track frame.

    Returns
    -------
    dict
        ``wake_time_s`` per aircraft (``UAV1``... as keys, leader included) and the total.
    """
    m = positions_m.shape[1]
    inside = np.zeros(positions_m.shape[:2], dtype=bool)
    for j in range(m):
        v = velocities_mps[:, j, :2]
        track = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)
        rel = positions_m - positions_m[:, j : j + 1]  # (K, M, 3)
        along = -np.einsum("kmi,ki->km", rel[..., :2], track)  # > 0 behind j
        cross = rel[..., 0] * -track[:, None, 1] + rel[..., 1] * track[:, None, 0]
        up = rel[..., 2]
        box = (
            (along > 0)
            & (along <= length_spans * span_m)
            & (np.abs(cross) <= lateral_spans * span_m)
            & (up >= -below_spans * span_m)
            & (up <= above_spans * span_m)
        )
        box[:, j] = False
        inside |= box
    per = inside.sum(axis=0) * dt_s
    return {
        "per_aircraft": {f"UAV{a}": float(per[a]) for a in range(m)},
        "total_s": float(per.sum()),
    }


def safety(run: Run, hops: np.ndarray, spec, span_m: float | None = None) -> dict:
    """Safety and formation-quality metrics of a run (separation, wake, the chain, spans).

    Parameters
    ----------
    run : Run
        The recorded run (leader and followers).
    hops : numpy.ndarray
        ``(N,)`` hops of each follower from the leader (:meth:`Topology.hops`).
    spec : SafetySpec
        The wake zone and the reference span.
    span_m : float, optional
        The aircraft's span (replaces ``spec.span_m``).

    Returns
    -------
    dict
        ``min_separation`` (m, pair, time), ``wake`` (time in a wake zone per aircraft),
        ``chain`` (each follower's hops, IAE and max error; whether errors grow down the chain)
        and the errors in spans, all over the scenario's horizon (``span_s``, the same span on
        every plant of a comparison: an aircraft run that the criterion extends keeps it).
    """
    with np.errstate(over="ignore", invalid="ignore"):  # a diverged run's errors overflow
        return _safety(run, hops, spec, span_m)


def _safety(run: Run, hops: np.ndarray, spec, span_m: float | None) -> dict:
    span = span_m or spec.span_m
    horizon = run.t_s <= run.horizon_s + 1e-9
    pos = np.concatenate([run.x0[:, None, :3], run.x[..., :3]], axis=1)[horizon]
    vel = np.concatenate([run.x0[:, None, 3:], run.x[..., 3:]], axis=1)[horizon]
    dt = float(run.t_s[1] - run.t_s[0]) if len(run.t_s) > 1 else 0.0
    err = position_error_norm(run)[horizon]
    t = run.t_s[horizon]
    iae_each = np.trapezoid(err, t, axis=0) if len(t) > 1 else np.zeros(err.shape[1])
    order = np.argsort(hops, kind="stable")
    finite = np.isfinite(hops)
    by_hop = {int(h): float(iae_each[hops == h].mean()) for h in np.unique(hops[finite])}
    grows = bool(len(by_hop) > 1 and all(np.diff([by_hop[h] for h in sorted(by_hop)]) > 0))
    # L2 gain of the transient from the nearest follower to the farthest down the graph
    l2 = np.sqrt(np.trapezoid(err**2, t, axis=0)) if len(t) > 1 else np.zeros(err.shape[1])
    near, far = order[finite[order]][[0, -1]] if finite.any() else (0, 0)
    l2_gain = float(l2[far] / l2[near]) if l2[near] > 0 and far != near else None
    closest = min_separation(pos, t)
    return {
        "span_s": [0.0, float(t[-1]) if len(t) else 0.0],
        "span_m": span,
        "min_separation": {**closest, "min_separation_spans": closest["min_separation_m"] / span},
        "wake": wake_time_s(
            pos,
            vel,
            dt,
            span,
            spec.wake_length_spans,
            spec.wake_lateral_spans,
            spec.wake_below_spans,
            spec.wake_above_spans,
        ),
        "chain": {
            "followers": [
                {
                    "uav": f"UAV{i + 1}",
                    "hops": None if not np.isfinite(hops[i]) else int(hops[i]),
                    "iae_m_s": float(iae_each[i]),
                    "max_error_m": float(err[:, i].max()) if len(err) else None,
                }
                for i in order
            ],
            "mean_iae_by_hops": {str(h): v for h, v in by_hop.items()},
            "errors_grow_down_the_chain": grows,
            "l2_gain_nearest_to_farthest": l2_gain,
        },
        "final_error_spans": float(err[-1].max() / span) if len(err) else None,
        "max_error_spans": float(err.max() / span) if len(err) else None,
    }


def figure_series(
    run: Run, rate_hz: int | None = None, series_hz: float = 10.0, max_points: int = 720
) -> dict:
    """The decimated series the report's figures take (:mod:`reports.figures`), as arrays.

    Positions, velocities, errors (Figs 12-13), observer errors, the delay, and for an
    aircraft plant its commanded and achieved acceleration and inner-loop envelope, about
    ``series_hz`` samples per second, and no more than ``max_points`` per line: a run that
    goes on to its cap (180 s, 300 s) is drawn with fewer samples per second, as many as a
    figure's width shows (the page's figures are SVG, whose size grows with every point;
    ``--series`` keeps the runs' full series).
    """
    dt = float(run.t_s[1] - run.t_s[0]) if len(run.t_s) > 1 else 1.0
    rate_hz = rate_hz or round(1.0 / dt)
    step = max(1, round(rate_hz / series_hz), math.ceil(len(run.t_s) / max_points))
    out = {
        "t_s": run.t_s[::step],
        "p_m": run.x[::step, :, :3],
        "p0_m": run.x0[::step, :3],
        "v_mps": run.x[::step, :, 3:],
        "v0_mps": run.x0[::step, 3:],
        "err_m": position_error_norm(run)[::step],
        "max_error": max_error(run)[::step],
        "abs_error": absolute_error(run)[::step],
        "obs_err": observer_error(run)[::step],
        "tau_s": run.tau_s[::step],
        "horizon_s": np.array(run.horizon_s),
    }
    ex = run.extras
    if ex and "u_mps2" in ex:
        k = len(ex["u_mps2"])
        out.update(
            {
                "u_mps2": ex["u_mps2"][:k:step, 1],
                "achieved_mps2": ex["achieved_mps2"][1:k:step, 1],
                # whether any follower's command was clipped within each sample's window
                "clipped": np.logical_or.reduceat(
                    ex["clipped"][:k, 1:].any(axis=1), np.arange(0, k, step)
                )
                if k
                else np.zeros(0, bool),
                **{
                    key: ex[key][:k:step, 1:]
                    for key in ("bank_rad", "alpha_rad", "load_factor", "throttle")
                },
            }
        )
    return out
