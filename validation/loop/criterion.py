"""The one criterion of every run: its stability class and its residual, decided here only.

A finite run cannot tell a slow divergence from a slow convergence by its final error, nor a
limit cycle from a loop still settling. So every run gets two numbers that are never merged:

* its **stability class**, from the growth rate of the error *envelope* with a confidence
  interval, decided only when the interval says so (the run goes on, up to
  ``criterion.cap_s``, until it does);
* its **residual**, the position error over the last ``criterion.window_s``: its maximum and
  rms (metres; the summaries add wingspans).

"Held" is one reading of the two against a tolerance: *stable* (converging or flat) and a
residual maximum within the tolerance (:func:`held_at`). A limit cycle of 1.7 m is "flat" with
a 1.7 m residual, held at a 2.2 m tolerance and not at 1.1 m; a divergence is "growing", held at
none.

The envelope is the modal amplitude ``a(t) = sqrt(sum_i |sigma_i,p|^2 + |sigma_i,v|^2 / w^2)``:
for an oscillation at ``w`` (the crossing frequency of the loop's stiffest mode, Eq. 13) it is
constant over a period, so ``ln a`` is close to linear in time and its slope is the growth rate
of the dominant characteristic root.

**The rate and its interval.** ``ln`` of the envelope's maximum over consecutive blocks of
``window_s / 8`` is fitted against time by least squares; the interval is Student's t at
``criterion.confidence`` (two-sided) on the blocks' residuals. Block maxima rather than samples:
the samples are correlated (a limit cycle's ripple, turbulence), the maxima of blocks longer
than the ripple are nearly independent and a periodic envelope leaves them on the line. Three
fits are read at each check: ``W``, the last window; ``P``, the window before it; ``S``, since
the horizon (and at least the last two windows; its interval allows for correlated blocks).
With ``g = criterion.growth_tol_per_s``, a fit is *decaying* when its interval lies below
``-g``, *growing* when above ``+g``, *flat* when the whole interval lies inside ``(-g, +g)`` (an
equivalence test: flat is shown, not assumed). Growth and flatness are fitted to the envelope
plus ``criterion.floor_m``: an error floor smaller than that (a trim drifting as fuel burns) is
not resolved; decay is fitted to the envelope itself.

**The classes**, judged every half window from the horizon on:

* ``growing``: ``W``, ``P`` and ``S`` all growing, and (before the cap) at least two windows
  run since the horizon. A burst that more than doubles one window and falls back
  (turbulence) does not settle it: the growth must persist over the window before and over
  everything since the horizon; nor does an error that grows out of the transient into a
  limit cycle and levels off (the c172x's elevator hysteresis builds its 1.75 m cycle over
  30-70 s of `small-signal`: it was called growing at 70 s, flat when watched longer).
* ``flat``: ``W`` flat, or at the cap ``S`` flat while ``W`` is neither growing nor decaying.
* ``converging``: ``W`` decaying, and the residual within ``FINE`` x the tolerance (so a held
  reading at any tolerance down to that is shown, not extrapolated), or the run at its cap
  with ``S`` decaying too; a run still decaying above that goes on to see where it settles.
  The error below :data:`FLOOR_M` is round-off: converging whatever its slope.
* ``undecided``: none of these at the cap. Not held, and said so.
* ``failed``: the run left the envelope (or its state stopped being finite).

The stopping rule does not depend on the tolerance, so :func:`held_at` reads a stored verdict
at any tolerance from ``FINE`` x the mission tolerance up; the report's tolerance curves do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import stats
from wingman.validation.loop.scenario import CriterionSpec

CLASSES = ("converging", "flat", "growing", "undecided", "failed")
STABLE = ("converging", "flat")
BLOCKS_PER_WINDOW = 8  # blocks of the late window whose maxima the rate is fitted to
MIN_BLOCKS = 4  # a fit over fewer blocks has no interval worth the name
FINE = 0.25  # a converging run goes on until its residual is within this x the tolerance
TOLERANCE_FACTORS = (0.25, 0.5, 1.0, 2.0, 4.0)  # the tolerances the reports read verdicts at
FLOOR_M = 1e-6  # errors below this are numerical round-off: converging whatever their slope
TRACK_HZ = 10.0  # rate at which the envelope is kept for the verdict


def stiffest_crossing_frequency_rad_s(
    pi: np.ndarray, position_gain: float, velocity_gain: float
) -> float:
    """Crossing frequency of the mode of Eq. 13 with the largest ``|lambda|`` (rad/s).

    ``w^4 = |lambda|^2 (f_p^2 + f_v^2 w^2)`` (see :mod:`wingman.controllers.stability`);
    1 rad/s when the gains give no crossing.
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
class Rate:
    """A growth-rate fit of ``ln`` envelope block maxima over a span, with its interval."""

    per_s: float
    lo_per_s: float
    hi_per_s: float
    span_s: tuple[float, float]

    def trend(self, growth_tol_per_s: float) -> str | None:
        """``decaying``, ``growing`` or ``flat`` when the interval says so, else None."""
        if self.hi_per_s < -growth_tol_per_s:
            return "decaying"
        if self.lo_per_s > growth_tol_per_s:
            return "growing"
        if -growth_tol_per_s < self.lo_per_s and self.hi_per_s < growth_tol_per_s:
            return "flat"
        return None


def growth_rate(
    t_s: np.ndarray,
    amplitude: np.ndarray,
    block_s: float,
    confidence: float = 0.9,
    correlated: bool = False,
) -> Rate:
    """Least-squares slope of ``ln`` of the envelope's block maxima (1/s), with its interval.

    Parameters
    ----------
    t_s, amplitude : numpy.ndarray
        Time and envelope over the span fitted (uniformly sampled).
    block_s : float
        Block length; the span holds ``round(span / block_s)`` blocks (at least
        :data:`MIN_BLOCKS`, or the interval is infinite).
    confidence : float
        Two-sided level of the Student-t interval on the slope.
    correlated : bool
        Allow for blocks correlated with their neighbours (a disturbance correlated over
        longer than a block): the interval is widened to the effective number of blocks.
    """
    span = (float(t_s[0]), float(t_s[-1])) if len(t_s) else (0.0, 0.0)
    blocks = min(len(t_s), max(1, round((span[1] - span[0]) / block_s)))
    if blocks < MIN_BLOCKS:
        return Rate(0.0, -math.inf, math.inf, span)
    tb = np.array([b.mean() for b in np.array_split(t_s, blocks)])
    yb = np.array([math.log(max(b.max(), 1e-300)) for b in np.array_split(amplitude, blocks)])
    x = tb - tb.mean()
    sxx = float(x @ x)
    slope = float(x @ (yb - yb.mean())) / sxx
    resid = yb - yb.mean() - slope * x
    # correlated blocks carry less information: the effective number n (1 - r1) / (1 + r1) of
    # the residuals' lag-1 autocorrelation r1 (Santer et al. 2000, J. Geophys. Res.
    # 105(D6):7337), in the variance and the degrees of freedom (at least one); r1 of a short
    # series is biased low, by about (1 + 4 r1) / n (Kendall 1954), added back
    ss = float(resid @ resid)
    n_eff = float(blocks)
    if correlated and ss > 0:
        r1 = float(resid[:-1] @ resid[1:]) / ss
        r1 = min(r1 + (1 + 4 * r1) / blocks, 0.99)
        n_eff = max(3.0, blocks * (1 - r1) / (1 + r1)) if r1 > 0 else n_eff
    se = math.sqrt(ss / (n_eff - 2) / sxx)
    q = float(stats.t.ppf(0.5 + 0.5 * confidence, n_eff - 2))
    return Rate(slope, slope - q * se, slope + q * se, span)


@dataclass(frozen=True)
class Verdict:
    """What the criterion decided for one run: its stability class and its residual."""

    stability: str
    held: bool
    reason: str
    rate: Rate | None
    window_s: tuple[float, float] | None
    end_time_s: float
    end_error_m: float | None
    residual_max_m: float | None
    residual_rms_m: float | None
    tolerance_m: float
    within_from_s: dict[float, float | None] = field(default_factory=dict)
    predicted_within_tolerance_s: float | None = None

    @property
    def verdict(self) -> str:
        """The stability class (the one word tables print)."""
        return self.stability

    @property
    def within_tolerance_from_s(self) -> float | None:
        """When the error last entered the mission tolerance and stayed (None: never)."""
        return self.within_from_s.get(1.0)

    def as_dict(self) -> dict:
        """JSON-ready fields (``verdict`` is the stability class)."""
        r = self.rate
        return {
            "verdict": self.stability,
            "held": self.held,
            "reason": self.reason,
            "growth_rate_per_s": None if r is None else r.per_s,
            "growth_rate_ci_per_s": None if r is None else [r.lo_per_s, r.hi_per_s],
            "growth_rate_span_s": None if r is None else list(r.span_s),
            "window_s": list(self.window_s) if self.window_s else None,
            "end_time_s": self.end_time_s,
            "end_error_m": self.end_error_m,
            "residual_max_m": self.residual_max_m,
            "residual_rms_m": self.residual_rms_m,
            "tolerance_m": self.tolerance_m,
            "within_tolerance_from_s": self.within_tolerance_from_s,
            "within_from_s": {f"{k:g}": v for k, v in self.within_from_s.items()},
            "predicted_within_tolerance_s": self.predicted_within_tolerance_s,
        }


def held_at(verdict: dict | None, tolerance_m: float) -> bool:
    """The held reading of a stored verdict at a tolerance: stable, residual within it.

    Read honestly for tolerances from ``FINE`` x the tolerance the run was judged at upward
    (a converging run goes on until its residual is within that).
    """
    if not verdict or verdict.get("verdict") not in STABLE:
        return False
    residual = verdict.get("residual_max_m")
    return residual is not None and residual <= tolerance_m


def _within_from(t_s: np.ndarray, error_m: np.ndarray, tolerance_m: float) -> float | None:
    above = np.flatnonzero(error_m > tolerance_m)
    if not above.size:
        return float(t_s[0])
    return float(t_s[above[-1] + 1]) if above[-1] + 1 < len(t_s) else None


def _ci(r: Rate) -> str:
    return f"{r.per_s:+.4f} 1/s [{r.lo_per_s:+.4f}, {r.hi_per_s:+.4f}]"


def judge(
    t_s: np.ndarray,
    error_m: np.ndarray,
    amplitude: np.ndarray,
    spec: CriterionSpec,
    at_cap: bool,
    failure: dict | None = None,
    horizon_s: float | None = None,
) -> Verdict | None:
    """The verdict on one run's envelope, or None when the data do not yet decide (go on).

    Parameters
    ----------
    t_s, error_m, amplitude : numpy.ndarray
        The run so far: time, ``max_i |sigma_i,p|`` and the modal amplitude (see
        :func:`envelope`), sampled at about :data:`TRACK_HZ`.
    spec : CriterionSpec
        The mission tolerance (m), the late window (s), the growth rate within +- which the
        envelope is flat (1/s) and the interval's confidence.
    at_cap : bool
        The run cannot go on: what is still open is ``undecided``.
    failure : dict, optional
        The run's failure (it left the envelope): the verdict is ``failed``.
    horizon_s : float, optional
        The scenario's horizon, from which ``S`` is fitted (default: the last two windows).
    """
    tol, window, g = spec.tolerance_m, spec.window_s, spec.growth_tol_per_s
    end = float(t_s[-1]) if len(t_s) else 0.0
    t0 = float(t_s[0]) if len(t_s) else 0.0
    if end - t0 < window - 1e-9 and not at_cap and failure is None:
        return None
    w = t_s >= end - window - 1e-9
    tw, ew = t_s[w], error_m[w]
    numbers: dict = {
        "window_s": (float(tw[0]), float(tw[-1])) if len(tw) else None,
        "end_time_s": end,
        "end_error_m": float(error_m[-1]) if len(error_m) else None,
        "residual_max_m": float(ew.max()) if len(ew) else None,
        "residual_rms_m": float(np.sqrt(np.mean(ew**2))) if len(ew) else None,
        "tolerance_m": tol,
        "within_from_s": {k: _within_from(t_s, error_m, k * tol) for k in TOLERANCE_FACTORS}
        if len(t_s)
        else {},
    }
    if failure is not None:
        reason = f"failed at {failure['time_s']:.1f} s ({failure['reason']})"
        return Verdict("failed", False, reason, None, **numbers)
    residual = numbers["residual_max_m"]
    if residual < FLOOR_M:
        return Verdict(
            "converging", True, f"error below {FLOOR_M:g} m (round-off)", None, **numbers
        )
    block = window / BLOCKS_PER_WINDOW

    raised = amplitude + spec.floor_m  # growth of errors below the floor is not resolved

    def fit(start: float, stop: float, signal: np.ndarray, correlated: bool = False):
        sel = (t_s >= start - 1e-9) & (t_s <= stop + 1e-9)
        if stop - start < window - 1e-9 or np.count_nonzero(sel) < MIN_BLOCKS:
            return None
        return growth_rate(t_s[sel], signal[sel], block, spec.confidence, correlated)

    since = max(min(horizon_s if horizon_s is not None else end, end - 2 * window), t0)
    short = end - t0 < window - 1e-9  # at the cap before one window: fit what there is
    W = fit(t0 if short else end - window, end, raised) or growth_rate(
        tw, raised[w], block, spec.confidence
    )
    P = fit(end - 2 * window, end - window, raised) if end - 2 * window >= t0 - 1e-9 else None
    S = fit(since, end, raised, correlated=True)
    Wd = fit(t0 if short else end - window, end, amplitude) or growth_rate(
        tw, amplitude[w], block, spec.confidence
    )
    Sd = fit(since, end, amplitude, correlated=True)
    trend = {
        name: (r.trend(g) if r is not None else None)
        for name, r in (("W", W), ("P", P), ("S", S), ("Wd", Wd), ("Sd", Sd))
    }
    held_text = f"residual {residual:.3g} m {'<=' if residual <= tol else '>'} {tol:g} m"

    def verdict(stability: str, rate: Rate, why: str, **extra) -> Verdict:
        held = stability in STABLE and residual <= tol
        return Verdict(stability, held, f"{why}; {held_text}", rate, **numbers, **extra)

    # before the cap, growth must be seen over two windows after the horizon: an error that
    # grows out of the transient into a limit cycle and levels off is not growing while it builds
    settled = horizon_s is None or end - horizon_s >= 2 * window - 1e-9
    if trend["W"] == trend["P"] == trend["S"] == "growing" and (settled or at_cap):
        return verdict("growing", S, f"envelope grows at {_ci(S)} since {S.span_s[0]:.0f} s")
    if trend["Wd"] == "decaying":
        if residual <= FINE * tol or (at_cap and (Sd is None or trend["Sd"] == "decaying")):
            predicted = None
            if residual > tol and Wd.per_s < 0:
                predicted = end + math.log(tol / numbers["end_error_m"]) / Wd.per_s
            why = f"envelope decays at {_ci(Wd)}"
            if predicted is not None:
                why += f", within {tol:g} m at about {predicted:.0f} s if it goes on so"
            return verdict("converging", Wd, why, predicted_within_tolerance_s=predicted)
        if not at_cap:
            return None  # still decaying: see where it settles
    if trend["W"] == "flat":
        return verdict("flat", W, f"envelope flat, {_ci(W)} within +-{g:g}")
    if not at_cap:
        return None
    if trend["S"] == "flat" and trend["W"] is None:
        return verdict("flat", S, f"envelope flat since {S.span_s[0]:.0f} s, {_ci(S)}")
    rates = ", ".join(f"{k} {_ci(r)}" for k, r in (("window", W), ("since horizon", S)) if r)
    return verdict("undecided", S or W, f"undecided at the cap ({rates})")


def describe(spec: CriterionSpec) -> str:
    """The criterion in one sentence, as the reports and ``wingman margins`` print it."""
    g, c = spec.growth_tol_per_s, spec.confidence
    return (
        f"held = stable (the envelope's growth rate, {c:.0%} interval, lies inside +-{g:g} 1/s "
        f"(flat) or below -{g:g} 1/s (converging)) and the residual (largest position error "
        f"over the last {spec.window_s:g} s) within {spec.tolerance_m:g} m; growing needs the "
        f"interval above +{g:g} 1/s over the last window, the one before and since the horizon, "
        f"two windows or more after it; "
        f"what is still open at the cap of {spec.cap_s:g} s is undecided (not held)"
    )
