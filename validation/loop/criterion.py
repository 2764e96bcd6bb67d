"""The one "held" criterion: does a run hold the formation? Decided here, and nowhere else.

A finite horizon cannot tell a slowly diverging formation from a converging one by its final
error alone (at tau = 1.9 s the ideal loop grows at about +0.01 1/s, which takes 70 s to double
an error). So the verdict rests on the growth rate of the error *envelope* over a stated late
window, together with the error over that window, and a run that is still converging but above
the tolerance goes on (up to ``criterion.cap_s``) until the verdict is clear.

The envelope is the modal amplitude ``a(t) = sqrt(sum_i |sigma_i,p|^2 + |sigma_i,v|^2 / w^2)``:
for an oscillation of frequency ``w`` (the crossing frequency of the loop's stiffest mode,
Eq. 13) it is constant over a period, so ``ln a`` is close to linear in time and its slope is the
growth rate of the dominant characteristic root. The slope is a least-squares fit over the last
``criterion.window_s``; its standard error measures how well a single exponential describes the
window (ripple and turbulence make it large).

Verdicts (``held`` for the first two):

* ``converged``: the position error stays within ``criterion.tolerance_m`` over the window and
  the envelope is not significantly growing;
* ``converging``: above the tolerance at the cap but decaying faster than
  ``criterion.growth_tol_per_s``, significantly (as for growth), the time it would reach the
  tolerance predicted; a limit cycle whose envelope drifts down by chance is not converging;
* ``bounded``: above the tolerance, neither growing nor decaying beyond the threshold;
* ``diverging``: growing faster than the threshold, significantly (slope > 3 standard errors of
  the fit to block means); a run still inside the tolerance, or whose envelope less than
  doubles over the window, goes on to the cap before it is called diverging, and there its
  growth is refitted over everything since the horizon (an error floor wanders, and noise
  correlated over longer than a block fools one window);
* ``failed``: the run left the envelope (or its state stopped being finite).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from wingman.validation.loop.scenario import CriterionSpec

HELD = ("converged", "converging")
VERDICTS = ("converged", "converging", "bounded", "diverging", "failed")
SIGNIFICANCE = 3.0  # growth counts only when the slope exceeds this many standard errors
BLOCKS = 8  # block means of the late window, for the slope's standard error
FLOOR_M = 1e-6  # errors below this are numerical round-off: converged whatever their slope
TRACK_HZ = 10.0  # rate at which the envelope is kept for the verdict
# Growth settled within one window: the envelope at least doubles over it. Slower growth is
# judged at the cap over everything since the horizon, because noise correlated over a block or
# longer (30 s navigation errors, turbulence) makes a 20 s window's slope look significant.
RESOLVED_GROWTH = math.log(2.0)


def stiffest_crossing_frequency_rad_s(
    pi: np.ndarray, position_gain: float, velocity_gain: float
) -> float:
    """Crossing frequency of the mode of Eq. 13 with the largest ``|lambda|`` (rad/s).

    ``w^4 = |lambda|^2 (f_p^2 + f_v^2 w^2)`` (see :mod:`controllers.stability`); 1 rad/s when
    the gains give no crossing.
    """
    lam = float(np.max(np.abs(np.linalg.eigvals(pi)))) if pi.size else 0.0
    fp, fv = position_gain, velocity_gain
    m2 = lam**2
    w2 = 0.5 * (m2 * fv**2 + math.sqrt(m2**2 * fv**4 + 4 * m2 * fp**2))
    return math.sqrt(w2) if w2 > 0 else 1.0


def envelope(sigma: np.ndarray, omega_rad_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Position error and modal amplitude of errors ``sigma (..., N, 6)``.

    Returns ``max_i |sigma_i,p|`` (m) and ``a = sqrt(sum_i |sigma_i,p|^2 + |sigma_i,v|^2 / w^2)``
    (m), each shaped like ``sigma[..., 0, 0]``.
    """
    p2 = np.einsum("...ni,...ni->...n", sigma[..., :3], sigma[..., :3])
    v2 = np.einsum("...ni,...ni->...n", sigma[..., 3:], sigma[..., 3:])
    return np.sqrt(p2.max(axis=-1)), np.sqrt(p2.sum(axis=-1) + v2.sum(axis=-1) / omega_rad_s**2)


@dataclass(frozen=True)
class Verdict:
    """What the criterion decided for one run, with the numbers it decided on."""

    verdict: str
    held: bool
    reason: str
    growth_rate_per_s: float | None
    growth_rate_se_per_s: float | None
    window_s: tuple[float, float] | None
    end_time_s: float
    end_error_m: float | None
    window_max_error_m: float | None
    within_tolerance_from_s: float | None
    predicted_within_tolerance_s: float | None

    def as_dict(self) -> dict:
        """JSON-ready fields."""
        return {
            "verdict": self.verdict,
            "held": self.held,
            "reason": self.reason,
            "growth_rate_per_s": self.growth_rate_per_s,
            "growth_rate_se_per_s": self.growth_rate_se_per_s,
            "window_s": list(self.window_s) if self.window_s else None,
            "end_time_s": self.end_time_s,
            "end_error_m": self.end_error_m,
            "window_max_error_m": self.window_max_error_m,
            "within_tolerance_from_s": self.within_tolerance_from_s,
            "predicted_within_tolerance_s": self.predicted_within_tolerance_s,
        }


def growth_rate(t_s: np.ndarray, amplitude: np.ndarray) -> tuple[float, float]:
    """Least-squares slope of ``ln a(t)`` (1/s) and its standard error.

    The samples of an envelope are strongly correlated (turbulence, a limit cycle), so the
    standard error is not that of the samples: it is the one of the same fit to the means of
    :data:`BLOCKS` consecutive blocks, nearly independent, which a clean exponential leaves on
    the line (a tiny error) and a wandering envelope does not.
    """
    y = np.log(np.maximum(amplitude, 1e-300))
    x = t_s - t_s.mean()
    sxx = float(x @ x)
    slope = float(x @ (y - y.mean())) / sxx
    blocks = min(BLOCKS, len(x))
    if blocks < 3:
        return slope, math.inf
    xb = np.array([b.mean() for b in np.array_split(x, blocks)])
    yb = np.array([b.mean() for b in np.array_split(y, blocks)])
    xb -= xb.mean()
    fit = float(xb @ (yb - yb.mean())) / float(xb @ xb)
    resid = yb - yb.mean() - fit * xb
    return slope, math.sqrt(float(resid @ resid) / (blocks - 2) / float(xb @ xb))


def judge(
    t_s: np.ndarray,
    error_m: np.ndarray,
    amplitude: np.ndarray,
    spec: CriterionSpec,
    at_cap: bool,
    failure: dict | None = None,
    horizon_s: float | None = None,
) -> Verdict | None:
    """The verdict on one run's envelope, or None when it is not yet clear (go on).

    Parameters
    ----------
    t_s, error_m, amplitude : numpy.ndarray
        The run so far: time, ``max_i |sigma_i,p|`` and the modal amplitude (see
        :func:`envelope`), sampled at about :data:`TRACK_HZ`.
    spec : CriterionSpec
        The mission tolerance (m), the late window over which the growth rate is fitted and
        the tolerance judged (s), and the growth (or decay) rate within +- which the envelope
        is "neither" (1/s).
    at_cap : bool
        The run cannot go on: an open question is answered as it stands.
    failure : dict, optional
        The run's failure (it left the envelope): the verdict is ``failed``.
    horizon_s : float, optional
        The scenario's horizon. A run that grows inside the tolerance, or slower than a
        doubling per window, goes on to the cap; there its growth is refitted over everything
        since the horizon (a longer baseline, which a wandering floor averages out and a slow
        divergence does not).
    """
    tolerance_m, window_s, growth_tol_per_s = spec.tolerance_m, spec.window_s, spec.growth_tol_per_s
    end = float(t_s[-1]) if len(t_s) else 0.0
    last_error = float(error_m[-1]) if len(error_m) else None
    if failure is not None:
        reason = f"failed at {failure['time_s']:.1f} s ({failure['reason']})"
        return Verdict("failed", False, reason, None, None, None, end, last_error, None, None, None)
    above = np.flatnonzero(error_m > tolerance_m)
    if not above.size:
        within_from = float(t_s[0])
    elif above[-1] + 1 < len(t_s):
        within_from = float(t_s[above[-1] + 1])
    else:
        within_from = None
    w = t_s >= end - window_s
    if end - float(t_s[0]) < window_s:  # the run is shorter than one window
        if not at_cap:
            return None
        w = np.ones_like(t_s, dtype=bool)
    tw, ew, aw = t_s[w], error_m[w], amplitude[w]
    window = (float(tw[0]), float(tw[-1]))
    worst = float(ew.max())
    if worst < FLOOR_M:
        reason = f"error below {FLOOR_M:g} m (round-off)"
        return Verdict(
            "converged",
            True,
            reason,
            None,
            None,
            window,
            end,
            last_error,
            worst,
            within_from,
            None,
        )
    rate, se = growth_rate(tw, aw) if len(tw) >= 3 else (0.0, math.inf)
    numbers = (rate, se, window, end, last_error, worst)
    growing = rate > growth_tol_per_s and rate > SIGNIFICANCE * se
    slow = rate * window_s < RESOLVED_GROWTH
    if growing and (worst <= tolerance_m or slow) and not at_cap:
        return None  # slow growth, or inside the tolerance: a wander, or divergence; go on
    since = t_s >= (horizon_s if horizon_s is not None else t_s[0])
    if at_cap and np.count_nonzero(since) >= 3 * len(tw):
        # at the cap: judge the growth over everything since the horizon, not one window
        rate, se = growth_rate(t_s[since], amplitude[since])
        window = (float(t_s[since][0]), float(t_s[since][-1]))
        numbers = (rate, se, window, end, last_error, worst)
    if rate > growth_tol_per_s and rate > SIGNIFICANCE * se:
        reason = f"envelope grows at {rate:+.4f} 1/s"
        return Verdict("diverging", False, reason, *numbers, within_from, None)
    if worst <= tolerance_m:
        reason = f"within {tolerance_m:g} m over the last {window[1] - window[0]:.0f} s"
        return Verdict("converged", True, reason, *numbers, within_from, None)
    if rate < -growth_tol_per_s and not at_cap:
        return None  # decaying above the tolerance: go on
    if rate < -growth_tol_per_s and rate < -SIGNIFICANCE * se:
        predicted = end + math.log(tolerance_m / last_error) / rate
        reason = (
            f"decaying at {rate:+.4f} 1/s, {last_error:.3g} m at the cap; within tolerance at "
            f"about {predicted:.0f} s"
        )
        return Verdict("converging", True, reason, *numbers, None, predicted)
    reason = (
        f"stays above {tolerance_m:g} m (up to {worst:.3g} m over the window), envelope rate "
        f"{rate:+.4f} +- {se:.4f} 1/s"
    )
    return Verdict("bounded", False, reason, *numbers, None, None)


def describe(spec: CriterionSpec) -> str:
    """The criterion in one sentence, as the reports and ``wingman margins`` print it."""
    tolerance_m, window_s = spec.tolerance_m, spec.window_s
    growth_tol_per_s, cap_s = spec.growth_tol_per_s, spec.cap_s
    return (
        f"held = converged (position error within {tolerance_m:g} m over the last {window_s:g} "
        f"s, envelope not growing) or converging (decaying faster than {growth_tol_per_s:g} 1/s "
        f"when the run reaches its cap of {cap_s:g} s); not held = failed, diverging (envelope "
        f"growing faster than {growth_tol_per_s:g} 1/s, by more than {SIGNIFICANCE:g} standard "
        f"errors) or bounded above the tolerance"
    )
