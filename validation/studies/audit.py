"""The claims audit: each claim of the paper against its control, judged by stated rules.

Every verdict is computed here from the numbers of ``wingman validate`` (never typed in), by a
rule printed beside it (:data:`RULES`), with the cause in the cell: the physical limit or the
ladder rung that breaks a claim, "failed at t s (reason)" for a run that left the envelope. The
one "held" criterion (:mod:`validation.loop.criterion`) decides convergence on every plant,
with one mission tolerance stated in metres and in wingspans; stochastic claims are judged over
several seeds (median and 90th percentile); the coupling claim is held against a gain-matched
baseline (the same modes of Pi without coupling), and a difference below the run-to-run spread
is "no resolvable effect". Plant-independent claims (the certificates) are judged once.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

SLOWER_SLACK_S = 5.0  # a plant is "slower than the ideal model" beyond this much later
SPREAD_SIGMAS = 2.0  # a paired difference below this many standard errors is not resolved
LAG_EXPLAINS = 0.10  # the lag model explains an observed margin within this fraction
VERDICT_CLASS = {
    "holds": "ok",
    "slower": "warn",
    "eroded": "warn",
    "no effect": "na",
    "fails": "bad",
    "not testable": "na",
}
RULES = {
    "observer": "holds if every observer error stays below 1 % of its start within 3 s "
    "(observers started at zero); fails otherwise, with the time it takes",
    "convergence": "the held criterion on the paper's joins (runs go on to the cap): holds if "
    "held and within the tolerance no more than 5 s after the ideal model; 'slower' if held "
    "later, with the airframe's minimum join time and its binding limit; fails otherwise, "
    "with the verdict's reason",
    "coupling": "coupling (a = 0.3) against the gain-matched baseline (a = 0 with each K_i "
    "raised to the same modes of Pi), paired over perturbed starts: holds if coupling lowers "
    "the summed IAE by more than 2 standard errors of the paired difference; 'no effect' "
    "within that; fails if the baseline does better",
    "delay_aware": "at tau = 0.2 s on a horizon long enough for both (the criterion's cap): "
    "holds if the delay-aware law is held and the delay-unaware one is not",
    "gust": "the paper's gust [15, 10, 8] m/s on each plant (the held criterion), and the "
    "largest held 1-cosine gust per direction from `wingman margins`",
    "random_delay": "over the seeds: holds if every seed is held; the median and 90th "
    "percentile of the final error are given",
    "turbulence": "over the seeds (each aircraft's Dryden turbulence seeded from the scenario "
    "seed; the ideal model has none): holds if every seed is held",
    "delay_margin": "the observed delay margin (largest held fixed delay) against the paper's "
    "LMI (Eq. 25, Jensen): holds if at least the delay it certifies; eroded if below it but at "
    "least the paper's 0.2 s; fails below 0.2 s. The lag theory is the double integrator with "
    "the airframe's identified lag (exact margin)",
}


def _g(value: float | None, fmt: str = ".3g") -> str:
    """A number for a cause, or a dash when there is none."""
    return "-" if value is None else format(value, fmt)


def verdict_text(kind: str, cause: str = "") -> dict[str, str]:
    """A cell: the verdict, its CSS class and its cause."""
    return {"verdict": kind, "class": VERDICT_CLASS[kind], "cause": cause}


def _failed(summary: dict) -> str:
    f = summary.get("failure") or {}
    return f"failed at {_g(f.get('time_s'), '.1f')} s ({f.get('reason')}, {f.get('aircraft')})"


def min_join_time(
    initial_errors_m: np.ndarray, leader_velocity_mps: np.ndarray, limits: dict
) -> dict[str, Any]:
    """The shortest time the airframe can make the scenario's joins in, and what binds it.

    Per follower, the initial error is split along the leader's track, across it and
    vertically; each is made at the airframe's identified limits: a climb or descent at the
    best sustained climb rate (or the dive limit), an along-track catch-up at the sustained
    along-track authority within the speed band (accelerate, cruise at the band's edge,
    decelerate), a lateral offset at the bank-limited lateral acceleration (rest to rest,
    ``2 sqrt(d / a)``). The largest over followers and axes is a lower bound on the join time.

    Parameters
    ----------
    initial_errors_m : numpy.ndarray
        ``(N, 3)`` initial position errors ``x_i(0) - x_0(0) - f_i`` (ENU).
    leader_velocity_mps : numpy.ndarray
        ``(3,)`` the leader's velocity (its horizontal direction is the track).
    limits : dict
        ``climb_rate_mps``, ``descent_rate_mps``, ``accel_mps2``, ``decel_mps2``,
        ``speed_up_mps``, ``speed_down_mps``, ``lateral_mps2``.

    Returns
    -------
    dict
        ``time_s``, ``binding`` (``climb``, ``descent``, ``catch-up``, ``fall-back`` or
        ``lateral``), ``follower`` and ``distance_m``.
    """
    v = np.asarray(leader_velocity_mps, float)[:2]
    track = v / np.linalg.norm(v) if np.linalg.norm(v) > 0 else np.array([1.0, 0.0])
    left = np.array([-track[1], track[0]])
    best = {"time_s": 0.0, "binding": None, "follower": None, "distance_m": 0.0}

    def along(d: float, a: float, dv: float) -> float:
        if a <= 0 or dv <= 0:
            return math.inf
        return 2 * math.sqrt(d / a) if d <= dv**2 / a else d / dv + dv / a

    for i, e in enumerate(np.asarray(initial_errors_m, float)):
        ahead, side, up = float(e[:2] @ track), float(e[:2] @ left), float(e[2])
        options = [
            (
                "descent" if up > 0 else "climb",
                abs(up) / (limits["descent_rate_mps"] if up > 0 else limits["climb_rate_mps"]),
                abs(up),
            ),
            # behind the slot (ahead < 0): speed up; ahead of it: slow down
            (
                "catch-up" if ahead < 0 else "fall-back",
                along(
                    abs(ahead),
                    *(
                        (limits["accel_mps2"], limits["speed_up_mps"])
                        if ahead < 0
                        else (limits["decel_mps2"], limits["speed_down_mps"])
                    ),
                ),
                abs(ahead),
            ),
            ("lateral", 2 * math.sqrt(abs(side) / limits["lateral_mps2"]), abs(side)),
        ]
        for name, t, d in options:
            if t > best["time_s"]:
                best = {"time_s": t, "binding": name, "follower": f"UAV{i + 1}", "distance_m": d}
    return best


def join_limits(config) -> dict[str, float]:
    """The limits :func:`min_join_time` uses, from an aircraft's identified tables."""
    pm, lim, auth, v = config.pointmass, config.limits, config.authority, config.trim.speed_mps
    climb = pm.climb_rate_max_mps or v * math.sin(math.radians(lim.climb_max_deg))
    accel = pm.sustained_along_track_max_mps2 or auth.along_track_max_mps2
    decel = -(pm.sustained_along_track_min_mps2 or auth.along_track_min_mps2)
    return {
        "climb_rate_mps": min(climb, v * math.sin(math.radians(lim.climb_max_deg))),
        "descent_rate_mps": v * math.sin(math.radians(lim.dive_max_deg)),
        "accel_mps2": accel,
        "decel_mps2": decel,
        "speed_up_mps": lim.speed_max_mps - v,
        "speed_down_mps": v - lim.speed_min_mps,
        "lateral_mps2": auth.lateral_mps2,
    }


def convergence(summary: dict | None, ideal: dict | None, join: dict | None) -> dict:
    """The convergence cell of one plant (see ``RULES["convergence"]``)."""
    if summary is None:
        return verdict_text("not testable")
    crit = summary.get("criterion") or {}
    if summary["status"] == "failed":
        return verdict_text("fails", _failed(summary))
    if not crit.get("held"):
        return verdict_text("fails", f"{crit.get('verdict')}: {crit.get('reason')}")
    t = crit.get("within_tolerance_from_s") or crit.get("predicted_within_tolerance_s")
    t_ideal = ((ideal or {}).get("criterion") or {}).get("within_tolerance_from_s")
    if t is None or t_ideal is None or t <= t_ideal + SLOWER_SLACK_S:
        return verdict_text("holds", f"within tolerance from {t:.0f} s" if t else "")
    cause = f"within tolerance from {t:.0f} s against {t_ideal:.0f} s ideal"
    if join is not None and join["binding"]:
        cause += (
            f"; the airframe needs at least {join['time_s']:.0f} s ({join['binding']}-limited: "
            f"{join['distance_m']:.0f} m for {join['follower']})"
        )
    return verdict_text("slower", cause)


def observer(summary: dict | None) -> dict:
    """The observer cell (Fig. 11)."""
    if summary is None:
        return verdict_text("not testable")
    if summary["status"] == "failed":
        return verdict_text("fails", _failed(summary))
    t = summary.get("observer_convergence_s")
    if t is not None and t <= 3.0:
        return verdict_text("holds", f"{t:.2f} s")
    return verdict_text("fails", "never within 1 %" if t is None else f"{t:.2f} s")


def paired(a: list[float], b: list[float]) -> dict[str, float]:
    """Mean and standard error of the paired differences ``a - b``."""
    d = np.asarray(a, float) - np.asarray(b, float)
    se = float(d.std(ddof=1) / math.sqrt(len(d))) if len(d) > 1 else math.inf
    return {"mean": float(d.mean()), "se": se, "n": len(d)}


def coupling(coupled: list[dict] | None, matched: list[dict] | None) -> dict:
    """The coupling cell: coupled against the gain-matched baseline (see RULES)."""
    if not coupled or not matched:
        return verdict_text("not testable")
    if any(r["status"] != "ok" for r in coupled + matched):
        bad = next(r for r in coupled + matched if r["status"] != "ok")
        return verdict_text("fails", _failed(bad) if bad.get("failure") else bad["status"])
    d = paired([r["iae"] for r in coupled], [r["iae"] for r in matched])
    cause = (
        f"summed IAE coupled minus gain-matched: {d['mean']:+.1f} +- {d['se']:.1f} m s "
        f"(paired, {d['n']} starts)"
    )
    if abs(d["mean"]) <= SPREAD_SIGMAS * d["se"]:
        return verdict_text("no effect", cause)
    return verdict_text("holds" if d["mean"] < 0 else "fails", cause)


def delay_aware(aware: dict | None, unaware: dict | None) -> dict:
    """The delay-aware cell (Fig. 14)."""
    if aware is None or unaware is None:
        return verdict_text("not testable")
    a, u = aware.get("criterion") or {}, unaware.get("criterion") or {}
    if aware["status"] == "failed":
        return verdict_text("fails", f"delay-aware {_failed(aware)}")
    cause = f"aware: {a.get('verdict')}; unaware: {u.get('verdict')} ({u.get('reason')})"
    return verdict_text("holds" if a.get("held") and not u.get("held") else "fails", cause)


def seeded(rows: list[dict] | None, span_m: float) -> dict:
    """A stochastic claim over seeds: held by all, with median and 90th percentile errors."""
    if not rows:
        return verdict_text("not testable")
    finals = np.array([r.get("final_error_m") or math.inf for r in rows])
    held = sum(bool((r.get("criterion") or {}).get("held")) for r in rows)
    med, p90 = float(np.median(finals)), float(np.percentile(finals, 90))
    joins = [
        t
        for r in rows
        if (t := (r.get("criterion") or {}).get("within_tolerance_from_s")) is not None
    ]
    joined = f", within the tolerance from {np.median(joins):.0f} s (median)" if joins else ""
    cause = (
        f"held in {held} of {len(rows)} seeds{joined}; error at the horizon median {med:.3g} m "
        f"({med / span_m:.2g} spans), 90th percentile {p90:.3g} m ({p90 / span_m:.2g} spans)"
    )
    return verdict_text("holds" if held == len(rows) else "fails", cause)


def delay_margin(observed: dict | None, lmi_s: float, theory: dict | None) -> dict:
    """The delay-margin cell: the observed margin against the LMI and the lag-augmented theory."""
    if observed is None:
        return verdict_text("not testable")
    m = observed["critical"] if observed["critical"] is not None else observed["held_up_to"]
    if observed["held_up_to"] is None:
        return verdict_text("fails", f"not held even at {_g(observed['critical'])} s")
    cause = f"held up to {_g(observed['held_up_to'])} s (critical {_g(m)} s)"
    if theory:
        cause += f"; theory with the airframe's lag: {_g(theory['exact_s'])} s"
        if abs(m - theory["exact_s"]) <= LAG_EXPLAINS * theory["exact_s"]:
            cause += " (the lag explains it)"
    if m < 0.2:
        return verdict_text("fails", cause)
    return verdict_text("holds" if m >= lmi_s else "eroded", cause)


def gust(summary: dict | None, margin_rows: list[dict]) -> dict:
    """The gust cell: the paper's gust, and in which directions it holds up to what."""
    if summary is None and not margin_rows:
        return verdict_text("not testable")
    parts = []
    if margin_rows:
        per = [
            f"{r['direction']} "
            + (f">{_g(r['held_up_to'])}" if r["critical"] is None else _g(r["critical"]))
            for r in sorted(margin_rows, key=lambda r: r["direction"])
        ]
        parts.append("held up to (m/s): " + ", ".join(per))
    if summary is not None:
        crit = summary.get("criterion") or {}
        state = _failed(summary) if summary["status"] == "failed" else crit.get("verdict")
        parts.insert(0, f"paper's gust: {state}")
        ok = crit.get("held") and summary["status"] != "failed"
    else:
        ok = all(r["critical"] is None for r in margin_rows)
    return verdict_text("holds" if ok else "fails", "; ".join(parts))


def ladder_row(rungs: dict[str, dict], names: tuple[str, ...]) -> dict[str, Any]:
    """One row of the fidelity ladder: each rung's summed IAE increment and share of the gap.

    ``rungs`` maps a rung name to ``{"iae", "status", "failure"}``; ``names`` orders them,
    cheapest first. Where a rung fails the row names the first one that does, with reason
    and time, and gives no shares (a share of a failed run is not a number).
    """
    first_failed = next((n for n in names if rungs[n]["status"] == "failed"), None)
    row: dict[str, Any] = {"iae": {n: rungs[n]["iae"] for n in names}, "first_failed": None}
    if first_failed is not None:
        f = rungs[first_failed].get("failure") or {}
        row["first_failed"] = {
            "rung": first_failed,
            "reason": f.get("reason"),
            "time_s": f.get("time_s"),
            "aircraft": f.get("aircraft"),
        }
        row["shares"] = None
        return row
    total = rungs[names[-1]]["iae"] - rungs[names[0]]["iae"]
    incs = {b: rungs[b]["iae"] - rungs[a]["iae"] for a, b in itertools.pairwise(names)}
    row["increments"] = incs
    row["shares"] = None if abs(total) < 1e-9 else {k: v / total for k, v in incs.items()}
    return row
