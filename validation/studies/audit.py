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
from scipy import stats
from wingman.validation.loop.criterion import held_at

SLOWER_SLACK_S = 5.0  # a plant is "slower than the ideal model" beyond this much later
EQUIVALENCE = 0.01  # a paired IAE difference within +- this x the IAE is "no effect"
LAG_EXPLAINS = 0.10  # the lag model explains an observed margin within this fraction
LEGEND = {  # every verdict word of the audit, defined once (the report prints this)
    "holds": "the claim's rule is met on that plant",
    "slower": "the formation converges, later than on the ideal model by more than 5 s",
    "eroded": "the stability boundary lies below the LMI-certified delay, above the paper's 0.2 s",
    "no effect": "the paired difference's interval lies within +-1 % of the IAE",
    "unresolved": "the paired difference's interval straddles the +-1 % equivalence margin",
    "fails": "the rule is not met; the cause says why",
    "not testable": "the plant has no run that tests the claim (turbulence on the ideal model)",
}
VERDICT_CLASS = {
    "holds": "ok",
    "slower": "warn",
    "eroded": "warn",
    "no effect": "na",
    "unresolved": "na",
    "fails": "bad",
    "not testable": "na",
}
TOLERANCE_CLAIMS = (
    "convergence",
    "delay_aware",
    "gust",
    "gust_wind",
    "gust_formed",
    "random_delay",
    "turbulence",
)
RULES = {
    "observer": "holds if every observer error stays below 1 % of its start within 3 s "
    "(observers started at zero); fails otherwise, with the time it takes",
    "convergence": "the criterion on the paper's joins (runs go on to the cap until their "
    "stability is decided): holds if held (stable, residual within the tolerance) and within "
    "the tolerance no more than 5 s after the ideal model; 'slower' if held later, with the "
    "airframe's minimum join time and its binding limit; fails otherwise, with the stability "
    "class and the residual",
    "coupling": "coupling (a = 0.3) against the paper's own control (a = 0, the same K), "
    "paired over random starts from two distributions about the slots (near: 20 m per axis; "
    "far: 100 m horizontally, 50 m vertically): per distribution, holds if the 95 % interval "
    "of the summed-IAE difference lies below -1 % of the control's IAE, fails if above +1 %, "
    "'no effect' if inside +-1 % (practically equivalent), 'unresolved' otherwise; the cell "
    "is the weaker of the two",
    "coupling_matched": "the same against the gain-matched baseline (a = 0 with each K_i "
    "raised to the diagonal of Pi: the same modes, so what is left is the coupling itself)",
    "delay_aware": "at tau = 0.2 s on a horizon long enough for both (the criterion's cap): "
    "holds if the delay-aware law is held and the delay-unaware one is not",
    "gust": "the paper's gust [15, 10, 8] m/s as it writes it, added to the velocity states: "
    "the ideal model only (an airframe has no such input; its rows are the wind's)",
    "gust_wind": "the same gust as a wind (the ideal model carried by it, the aircraft flying "
    "through it), during the join: held by the criterion; with the largest held 1-cosine "
    "gust per direction from `wingman margins`",
    "gust_formed": "the same gust as a wind on a formation that starts formed up, so the gust "
    "is the only excitation: held by the criterion",
    "random_delay": "over the seeds: holds if every seed is held, with the Wilson 95 % "
    "interval of the fraction held and the residual's median and 90th percentile",
    "turbulence": "over the seeds (each aircraft's Dryden turbulence seeded from the scenario "
    "seed; the ideal model has none): holds if every seed is held, with the Wilson 95 % "
    "interval of the fraction held",
    "delay_margin": "the stability boundary (the largest fixed delay at which small errors do "
    "not grow: converging or flat, whatever the residual) against the paper's LMI (Eq. 25, "
    "Jensen), a stability certificate: holds if at least the delay it certifies; eroded if "
    "below it but at least the paper's 0.2 s; fails below 0.2 s. The precision margin (the "
    "largest delay held at the tolerance) is given beside it; the lag theory is the double "
    "integrator with the airframe's identified lag (exact margin)",
}


def _g(value: float | None, fmt: str = ".3g") -> str:
    """A number for a cause, or a dash when there is none."""
    return "-" if value is None else format(value, fmt)


def verdict_text(kind: str, cause: str = "", crit: dict | None = None) -> dict[str, Any]:
    """A cell: the verdict, its CSS class and its cause.

    With ``crit`` (a run's criterion) the cell also carries the run's stability class and
    residual, shown beside the verdict.
    """
    cell: dict[str, Any] = {"verdict": kind, "class": VERDICT_CLASS[kind], "cause": cause}
    if crit and crit.get("verdict") != "failed":  # a failed run's residual is no figure
        cell["stability"] = crit.get("verdict")
        cell["residual_m"] = crit.get("residual_max_m")
    return cell


def _held(crit: dict, k: float) -> bool:
    """The held reading of a run's criterion at ``k`` x its mission tolerance."""
    return held_at(crit, k * crit.get("tolerance_m", math.inf))


def _state(crit: dict) -> str:
    """A run's stability class and residual, as a cell's cause says them."""
    res = crit.get("residual_max_m")
    return (
        f"{crit.get('verdict')}, residual {_g(res)} m" if res is not None else crit.get("verdict")
    )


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


def convergence(
    summary: dict | None, ideal: dict | None, join: dict | None, k: float = 1.0
) -> dict:
    """The convergence cell of one plant at ``k`` x the tolerance (see ``RULES["convergence"]``)."""
    if summary is None:
        return verdict_text("not testable")
    crit = summary.get("criterion") or {}
    if summary["status"] == "failed":
        return verdict_text("fails", _failed(summary), crit)
    if not _held(crit, k):
        return verdict_text("fails", f"{_state(crit)}: {crit.get('reason')}", crit)
    t = (crit.get("within_from_s") or {}).get(f"{k:g}")
    t_ideal = (((ideal or {}).get("criterion") or {}).get("within_from_s") or {}).get(f"{k:g}")
    if t is None or t_ideal is None or t <= t_ideal + SLOWER_SLACK_S:
        return verdict_text("holds", f"within tolerance from {t:.0f} s" if t else "", crit)
    cause = f"within tolerance from {t:.0f} s against {t_ideal:.0f} s ideal"
    if join is not None and join["binding"]:
        cause += (
            f"; the airframe needs at least {join['time_s']:.0f} s ({join['binding']}-limited: "
            f"{join['distance_m']:.0f} m for {join['follower']})"
        )
    return verdict_text("slower", cause, crit)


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


def coupling(
    coupled: dict[str, list[dict]] | None, control: dict[str, list[dict]] | None, name: str
) -> dict:
    """A coupling cell: coupled against one control over paired random starts (see RULES).

    ``coupled`` and ``control`` map each start distribution to its runs (start k the same in
    both). Per distribution: the mean paired difference of the summed IAE, its t interval
    (95 %) and the fraction of starts where coupling does better; the verdict from the
    interval against the practical-equivalence margin of :data:`EQUIVALENCE` x the control's
    mean IAE, each distribution judged alone and the cell's verdict the weaker of the two.
    """
    if not coupled or not control:
        return verdict_text("not testable")
    parts, verdicts = [], []
    for spread, runs in coupled.items():
        base = control[spread]
        if any(r["status"] != "ok" for r in runs + base):
            bad = next(r for r in runs + base if r["status"] != "ok")
            return verdict_text("fails", f"{spread} starts: " + _failed(bad))
        d = np.array([a["iae"] for a in runs]) - np.array([b["iae"] for b in base])
        se = float(d.std(ddof=1) / math.sqrt(len(d))) if len(d) > 1 else math.inf
        lo, hi = (
            (d.mean(), d.mean()) if se == 0 else stats.t.interval(0.95, len(d) - 1, d.mean(), se)
        )
        if not math.isfinite(se):
            lo, hi = -math.inf, math.inf
        margin = EQUIVALENCE * float(np.mean([b["iae"] for b in base]))
        if hi < -margin:
            verdicts.append("holds")
        elif lo > margin:
            verdicts.append("fails")
        elif -margin < lo and hi < margin:
            verdicts.append("no effect")
        else:
            verdicts.append("unresolved")
        better = int((d < 0).sum())
        parts.append(
            f"{spread} starts: coupled minus {name} {d.mean():+.1f} m s [{lo:+.1f}, {hi:+.1f}] "
            f"(95 %, {len(d)} paired; {100 * d.mean() / (margin / EQUIVALENCE):+.2f} % of the "
            f"IAE; coupling better in {better} of {len(d)})"
        )
    order = ("fails", "unresolved", "no effect", "holds")
    return verdict_text(min(verdicts, key=order.index), "; ".join(parts))


def delay_aware(aware: dict | None, unaware: dict | None, k: float = 1.0) -> dict:
    """The delay-aware cell (Fig. 14) at ``k`` x the tolerance."""
    if aware is None or unaware is None:
        return verdict_text("not testable")
    a, u = aware.get("criterion") or {}, unaware.get("criterion") or {}
    if aware["status"] == "failed":
        return verdict_text("fails", f"delay-aware {_failed(aware)}", a)
    cause = f"aware: {_state(a)}; unaware: {_state(u)}"
    return verdict_text("holds" if _held(a, k) and not _held(u, k) else "fails", cause, a)


def seeded(rows: list[dict] | None, span_m: float, k: float = 1.0) -> dict:
    """A stochastic claim over seeds at ``k`` x the tolerance: held by all, with intervals.

    The fraction held carries its Wilson 95 % interval (10 of 10 held still allows up to
    28 % of seeds not held); the residual its median and 90th percentile.
    """
    from wingman.validation.studies.montecarlo import wilson_interval

    if not rows:
        return verdict_text("not testable")
    crits = [r.get("criterion") or {} for r in rows]
    res = np.array([c.get("residual_max_m") or math.inf for c in crits])
    held = sum(_held(c, k) for c in crits)
    lo, hi = wilson_interval(held, len(rows))
    med, p90 = float(np.median(res)), float(np.percentile(res, 90))
    classes = sorted({str(c.get("verdict")) for c in crits})
    joins = [t for c in crits if (t := (c.get("within_from_s") or {}).get(f"{k:g}")) is not None]
    joined = f", within the tolerance from {np.median(joins):.0f} s (median)" if joins else ""
    cause = (
        f"held in {held} of {len(rows)} seeds, P(held) in [{lo:.2f}, {hi:.2f}] (Wilson 95 %) "
        f"({', '.join(classes)}){joined}; residual median {med:.3g} m ({med / span_m:.2g} "
        f"spans), 90th percentile {p90:.3g} m ({p90 / span_m:.2g} spans)"
    )
    return verdict_text("holds" if held == len(rows) else "fails", cause)


def delay_margin(
    boundary: dict | None, precision: dict | None, lmi_s: float, theory: dict | None
) -> dict:
    """The delay-margin cell: the stability boundary against the LMI.

    The precision margin (held at the tolerance) and the lag-augmented theory are given beside.
    """
    if boundary is None:
        return verdict_text("not testable")
    if boundary["held_up_to"] is None:
        return verdict_text("fails", f"small errors grow even at {_g(boundary['critical'])} s")
    m = boundary["critical"] if boundary["critical"] is not None else boundary["held_up_to"]
    cause = f"stability boundary {_g(m)} s"
    if boundary["bracket"]:
        cause += f" [{_g(boundary['bracket'][0])}, {_g(boundary['bracket'][1])}]"
    else:
        cause += " (stable over the whole range)"
    if not boundary.get("monotone", True):
        cause += f" ({boundary['held_set_text']})"
    if precision is not None:
        held = precision["held_up_to"]
        cause += "; precision margin " + (
            f"{_g(held)} s"
            if held is not None
            else f"none (not held even at {_g(precision['critical'])} s)"
        )
    if theory:
        cause += f"; theory with the airframe's lag: {_g(theory['exact_s'])} s"
        if abs(m - theory["exact_s"]) <= LAG_EXPLAINS * theory["exact_s"]:
            cause += " (the lag explains it)"
    if m < 0.2:
        return verdict_text("fails", cause)
    return verdict_text("holds" if m >= lmi_s else "eroded", cause)


def gust(summary: dict | None, margin_rows: list[dict], k: float = 1.0, when: str = "") -> dict:
    """A gust cell: the run's verdict, in which directions it holds up to what, and when."""
    if summary is None and not margin_rows:
        return verdict_text("not testable")
    parts = []
    if margin_rows:
        per = [
            f"{r['direction']} " + _held_up_to(r, k)
            for r in sorted(margin_rows, key=lambda r: r["direction"])
        ]
        parts.append("held up to (m/s): " + ", ".join(per))
    crit = None
    if summary is not None:
        crit = summary.get("criterion") or {}
        state = _failed(summary) if summary["status"] == "failed" else _state(crit)
        parts.insert(0, state)
        ok = _held(crit, k) and summary["status"] != "failed"
    else:
        ok = all(_reading(r, k)["critical"] is None for r in margin_rows)
    if when:
        parts.append(when)
    return verdict_text("holds" if ok else "fails", "; ".join(parts), crit)


def _reading(row: dict, k: float) -> dict:
    """A margins row read at ``k`` x the tolerance (its own first crossing at 1)."""
    return row if k == 1.0 or "by_tolerance" not in row else row["by_tolerance"][f"{k:g}"]


def _held_up_to(row: dict, k: float = 1.0) -> str:
    """``>30``, ``20.6`` or ``none`` for a margins row read at ``k`` x the tolerance."""
    r = _reading(row, k)
    if r["critical"] is None:
        return f">{_g(r['held_up_to'])}"
    text = "none" if r["held_up_to"] is None else _g(r["held_up_to"])
    return text + ("" if r.get("monotone", True) else " (not monotone)")


COMMUTING = ("limits", "lag")  # rungs that switch on independently (the ideal model's plant)


def ladder_row(
    rungs: dict[str, dict], names: tuple[str, ...], lag_alone: dict | None = None
) -> dict[str, Any]:
    """One row of the fidelity ladder: summed IAE per rung, shares only where they are defined.

    ``rungs`` maps a rung name to ``{"iae", "status", "failure"}``; ``names`` orders them,
    cheapest first (each rung holds the ones below it). The acceleration limits and the
    inner-loop lag switch on independently on the ideal model's plant: with ``lag_alone`` (the
    lag without the limits) each gets its order-averaged (Shapley) share of the gap, and their
    interaction ``IAE(both) - IAE(limits) - IAE(lag) + IAE(ideal)`` is shown (split evenly
    between them by the Shapley value). The point mass, 6-DoF and the disturbance contain the
    rungs below them: they do not commute with them, so their cumulative increments are given
    and no share. Where a rung fails the row names the first one that does and gives no shares.
    """
    first_failed = next((n for n in names if rungs[n]["status"] == "failed"), None)
    row: dict[str, Any] = {
        "iae": {n: rungs[n]["iae"] for n in names},
        "first_failed": None,
        "shares": None,
        "shapley": None,
    }
    if lag_alone is not None:
        row["iae"]["lag_alone"] = lag_alone["iae"]
    if first_failed is not None:
        f = rungs[first_failed].get("failure") or {}
        row["first_failed"] = {
            "rung": first_failed,
            "reason": f.get("reason"),
            "time_s": f.get("time_s"),
            "aircraft": f.get("aircraft"),
        }
        return row
    total = rungs[names[-1]]["iae"] - rungs[names[0]]["iae"]
    row["increments"] = {b: rungs[b]["iae"] - rungs[a]["iae"] for a, b in itertools.pairwise(names)}
    ok = lag_alone is not None and lag_alone.get("status") != "failed"
    if ok and all(n in rungs for n in ("ideal", *COMMUTING)):
        base, lim, both = rungs["ideal"]["iae"], rungs["limits"]["iae"], rungs["lag"]["iae"]
        lag = lag_alone["iae"]
        row["shapley"] = {
            "limits": 0.5 * ((lim - base) + (both - lag)),
            "lag": 0.5 * ((lag - base) + (both - lim)),
            "interaction": both - lim - lag + base,
        }
        if abs(total) > 1e-9:
            row["shares"] = {k: v / total for k, v in row["shapley"].items()}
    return row
