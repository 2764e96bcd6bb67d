"""``wingman validate``: run the validation set, judge the paper's claims, build the report.

Every run is independent, so the set is a list of tasks run on a pool of processes (one per
core); each task returns its metrics and a decimated copy of the time series the figures need.
The verdicts follow the rules in :data:`RULES`, computed from the numbers, never typed in.
"""

from __future__ import annotations

import hashlib
import os
import sys
import time
from concurrent.futures import as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from validation.loop import metrics
from validation.loop.scenario import builtin_aircraft, load_aircraft, load_scenario, paper_table4
from validation.loop.simulate import Run, simulate
from validation.output import dumps, strict, write_text_atomic
from validation.studies.certify import (
    DIVERGED_FRACTION,
    MARGIN_SEARCH_FACTOR,
    observed_delay_margin,
    stability_result,
)
from validation.studies.workers import process_pool

SERIES_HZ = 10  # sample rate of the series kept for the figures
COUPLING_GAINS = (0.0, 0.1, 0.2, 0.3)
CONVERGED_M = {"ideal": 1.0, "jsbsim": 5.0}  # final error that counts as converged
ERODED_M = 20.0  # final error up to which a claim holds "with margin eroded"
RULES = {
    "observer": "holds if every observer error stays below 1 % of its start within 3 s; "
    "eroded within 6 s; fails otherwise",
    "convergence": "holds if the run stays in the envelope and the final error is below "
    "1 m (ideal) / 5 m (JSBSim); eroded below 20 m; fails otherwise",
    "coupling": "holds if the summed IAE decreases at every step a = 0, 0.1, 0.2, 0.3 and by "
    "at least 5 % from a = 0 to 0.3; eroded if it decreases from a = 0 to 0.3 at "
    "all; fails otherwise",
    "delay_aware": "holds if the delay-aware law converges (as for convergence) at tau = 0.2 s "
    "and the delay-unaware one ends at least 5x further and above 1 m; "
    "fails otherwise",
    "gust": "as for convergence, on the gust scenario",
    "random_delay": "as for convergence, on the random-delay scenario",
    "lmi": "holds if the LMI certifies tau = 0.2 s and the observed margin is at least the "
    "LMI's; eroded if the observed margin is below the LMI's but at least 0.2 s; fails "
    "if it is below 0.2 s",
    "norm_bound": "holds if Eq. 26-27 with the Q, R of an LMI certificate admits tau = 0.2 s; "
    "fails otherwise (a property of the gains: not testable on a plant)",
}


@dataclass(frozen=True)
class ValidationSet:
    """What ``wingman validate`` runs."""

    scenarios: tuple[str, ...]
    aircraft: tuple[str, ...]
    sweep_scenario: str = "paper"
    margin_scenario: str = "small-signal"
    margin_tol_steps: int = 3


def validation_set(quick: bool, scenarios: list[str], aircraft: list[str]) -> ValidationSet:
    """The full set, the CI-sized ``--quick`` one, or the user's choice of scenarios/aircraft."""
    base = (
        "paper",
        "observer-zero",
        "traditional",
        "delay-unaware",
        "gust",
        "random-delay",
        "small-signal",
    )
    chosen = tuple(scenarios) or (base if quick else (*base, "no-delay", "turbulence"))
    fleet = tuple(aircraft) or (("c172p",) if quick else tuple(builtin_aircraft()))
    return ValidationSet(chosen, fleet, margin_tol_steps=6 if quick else 3)


def _decimate(run: Run, rate_hz: int) -> dict[str, Any]:
    step = max(1, round(rate_hz / SERIES_HZ))
    out = {
        "t_s": run.t_s[::step],
        "p_m": run.x[::step, :, :3],
        "p0_m": run.x0[::step, :3],
        "v_mps": run.x[::step, :, 3:],
        "v0_mps": run.x0[::step, 3:],
        "err_m": metrics.position_error_norm(run)[::step],
        "max_error": metrics.max_error(run)[::step],
        "abs_error": metrics.absolute_error(run)[::step],
        "obs_err": metrics.observer_error(run)[::step],
        "tau_s": run.tau_s[::step],
    }
    ex = run.extras
    if ex:
        k = len(ex["u_mps2"])
        out.update(
            {
                "u_mps2": ex["u_mps2"][:k:step, 1],
                "achieved_mps2": ex["achieved_mps2"][1:k:step, 1],
                "clipped": ex["clipped"][:k:step, 1:].any(axis=1),
                **{
                    key: ex[key][:k:step, 1:]
                    for key in ("bank_rad", "alpha_rad", "load_factor", "throttle")
                },
            }
        )
    return out


def _summary(run: Run, scenario) -> dict[str, Any]:
    m = metrics.summary(run, scenario.metrics.settling_fraction, scenario.metrics.observer_fraction)
    m["name"] = scenario.name
    m["description"] = scenario.description
    m["status"] = "failed" if run.failure else "ok"
    m["failure"] = run.failure
    m["initial_error_m"] = float(metrics.position_error_norm(run)[0].max())
    return m


def task_ideal(name: str, overrides: dict) -> dict[str, Any]:
    """One ideal-model run."""
    s = load_scenario(name, overrides)
    run = simulate(s)[0]
    return {"summary": _summary(run, s), "series": _decimate(run, s.simulation.rate_hz)}


def task_fly(name: str, aircraft: str, overrides: dict) -> dict[str, Any]:
    """One JSBSim run with its ideal twin, the fidelity metrics and the gap decomposition."""
    from validation.loop.flight import adapt_to_aircraft, fidelity, fly, gap_runs

    s, config = load_scenario(name, overrides), load_aircraft(aircraft)
    jsb, ideal = fly(s, config)
    adapted = adapt_to_aircraft(s, config)
    jsb_summary, ideal_summary = _summary(jsb, adapted), _summary(ideal, adapted)
    gap = {k: metrics.summary(r)["iae"] for k, r in gap_runs(adapted, config).items()}
    gap.update(ideal=ideal_summary["iae"], jsbsim=jsb_summary["iae"])
    return {
        "summary": {**jsb_summary, "fidelity": fidelity(jsb, ideal), "gap_iae": gap},
        "ideal_summary": ideal_summary,
        "series": _decimate(jsb, s.simulation.rate_hz),
        "ideal_series": _decimate(ideal, s.simulation.rate_hz),
    }


def task_margin(name: str, aircraft: str | None, hi_s: float, tol_steps: int) -> dict[str, Any]:
    """Observed delay margin of a built-in scenario (:func:`certify.observed_delay_margin`)."""
    config = load_aircraft(aircraft) if aircraft else None
    return observed_delay_margin(load_scenario(name), config, hi_s, tol_steps)


def _verdict_convergence(summary: dict | None, plant: str) -> str:
    if summary is None:
        return "not testable"
    if summary["status"] == "failed":
        return "fails"
    final = summary["final_error_m"]
    if final <= CONVERGED_M[plant]:
        return "holds"
    return "holds with margin eroded" if final <= ERODED_M else "fails"


def _verdict_observer(summary: dict | None) -> str:
    if summary is None or summary["status"] == "failed":
        return "not testable" if summary is None else "fails"
    t = summary["observer_convergence_s"]
    if t is not None and t <= 3.0:
        return "holds"
    return "holds with margin eroded" if t is not None and t <= 6.0 else "fails"


def _verdict_coupling(iae_by_gain: list[float] | None) -> str:
    if not iae_by_gain:
        return "not testable"
    steps = np.diff(iae_by_gain)
    if np.all(steps < 0) and iae_by_gain[-1] <= 0.95 * iae_by_gain[0]:
        return "holds"
    return "holds with margin eroded" if iae_by_gain[-1] < iae_by_gain[0] else "fails"


def _verdict_delay_aware(aware: dict | None, unaware: dict | None, plant: str) -> str:
    if aware is None or unaware is None:
        return "not testable"
    if _verdict_convergence(aware, plant) == "fails":
        return "fails"
    a, u = aware["final_error_m"], unaware["final_error_m"]
    return "holds" if u >= max(5 * a, 1.0) else "fails"


def _verdict_lmi(lmi_s: float, certifies: bool, observed: dict | None) -> str:
    if observed is None:
        return "not testable"
    margin = observed.get("observed_margin_s") or observed.get("at_least_s")
    if margin < 0.2:
        return "fails"
    return "holds" if certifies and margin >= lmi_s else "holds with margin eroded"


def judge(results: dict, vset: ValidationSet, stability: dict) -> list[dict[str, Any]]:
    """The claims audit: one row per claim, one verdict per plant, by the rules in RULES."""
    plants = ["ideal", *vset.aircraft]

    def get(scenario: str, plant: str) -> dict | None:
        key = ("ideal", scenario) if plant == "ideal" else ("fly", scenario, plant)
        return results[key]["summary"] if key in results else None

    def final(scenario: str, plant: str) -> float | None:
        return (get(scenario, plant) or {}).get("final_error_m")

    def sweep(plant: str) -> list[float] | None:
        keys = [("sweep", a, plant) for a in COUPLING_GAINS]
        if not all(k in results for k in keys):
            return None
        return [sum(results[k]["summary"]["iae"].values()) for k in keys]

    def kind(plant: str) -> str:
        return "ideal" if plant == "ideal" else "jsbsim"

    def converges(claim: str, text: str, scenario: str) -> tuple:
        return (
            claim,
            text,
            lambda p: _verdict_convergence(get(scenario, p), kind(p)),
            lambda p: final(scenario, p),
        )

    st = stability
    rows = [
        (
            "observer",
            "Observer converges within 3 s (Fig. 11)",
            lambda p: _verdict_observer(get("observer-zero", p)),
            lambda p: (get("observer-zero", p) or {}).get("observer_convergence_s"),
        ),
        converges("convergence", "The formation converges (Figs 8-10)", "paper"),
        (
            "coupling",
            "Coupling accelerates convergence, more with larger a (Figs 12-13, Table 4)",
            lambda p: _verdict_coupling(sweep(p)),
            sweep,
        ),
        (
            "delay_aware",
            "Delay-aware law holds the formation at tau = 0.2 s; delay-unaware fails (Fig. 14)",
            lambda p: _verdict_delay_aware(get("paper", p), get("delay-unaware", p), kind(p)),
            lambda p: [final("paper", p), final("delay-unaware", p)],
        ),
        converges("gust", "Smooth convergence under the 1-cosine gust (Figs 16-17)", "gust"),
        converges(
            "random_delay",
            "Smooth convergence under random delay 0.15-0.25 s (Figs 18-19)",
            "random-delay",
        ),
        (
            "lmi",
            "The LMI (Eq. 25) guarantees stability at the delay",
            lambda p: _verdict_lmi(
                st["lmi_max_tau_s"], st["lmi_certifies_tau"], results.get(("margin", p))
            ),
            lambda p: results.get(("margin", p)),
        ),
    ]
    audit = [
        {
            "claim": claim,
            "statement": text,
            "rule": RULES[claim],
            "verdicts": {p: verdict(p) for p in plants},
            "values": {p: value(p) for p in plants},
        }
        for claim, text, verdict, value in rows
    ]
    norm_ok = st["norm_bound_max_tau_s"] >= 0.2
    audit.append(
        {
            "claim": "norm_bound",
            "statement": "Eq. 26-27 bounds the admissible delay",
            "rule": RULES["norm_bound"],
            "verdicts": {
                p: ("holds" if norm_ok else "fails") if p == "ideal" else "not testable"
                for p in plants
            },
            "values": {p: st["norm_bound_max_tau_s"] if p == "ideal" else None for p in plants},
        }
    )
    return audit


def tasks_for(vset: ValidationSet, exact_margin_s: float) -> list[tuple]:
    """Every independent task of the set, as ``(key, function, args)``, longest first."""
    hi, tol = MARGIN_SEARCH_FACTOR * exact_margin_s, vset.margin_tol_steps
    tasks = [
        (("margin", ac), task_margin, (vset.margin_scenario, ac, hi, tol)) for ac in vset.aircraft
    ]
    tasks.append((("margin", "ideal"), task_margin, (vset.margin_scenario, None, hi, tol)))
    for name in vset.scenarios:
        tasks.append((("ideal", name), task_ideal, (name, {})))
        tasks += [(("fly", name, ac), task_fly, (name, ac, {})) for ac in vset.aircraft]
    for a in COUPLING_GAINS:
        ov = {"controller.coupling_gain": a}
        tasks.append((("sweep", a, "ideal"), task_ideal, (vset.sweep_scenario, ov)))
        tasks += [
            (("sweep", a, ac), task_fly, (vset.sweep_scenario, ac, ov)) for ac in vset.aircraft
        ]
    return tasks


def _run_task(fn, args: tuple) -> tuple[dict, float]:
    start = time.perf_counter()
    result = fn(*args)
    return result, time.perf_counter() - start


def run_tasks(tasks: list[tuple], workers: int) -> dict:
    """Run tasks on a process pool with progress and ETA on stderr."""
    results: dict = {}
    start = time.perf_counter()
    with process_pool(workers) as pool:
        futures = {pool.submit(_run_task, fn, args): key for key, fn, args in tasks}
        for i, fut in enumerate(as_completed(futures), 1):
            key = futures[fut]
            results[key], took = fut.result()
            elapsed = time.perf_counter() - start
            eta = elapsed / i * (len(tasks) - i)
            label = " ".join(str(k) for k in key)
            print(
                f"[{i}/{len(tasks)}] {label} ({took:.1f} s)  elapsed {elapsed:.0f} s, "
                f"ETA {eta:.0f} s",
                file=sys.stderr,
            )
    return results


def scenario_hash(name: str) -> str:
    """Short hash of a scenario's resolved parameters (printed on every page)."""
    return hashlib.sha256(repr(load_scenario(name)).encode()).hexdigest()[:12]


def validate(
    out: Path,
    quick: bool = False,
    scenarios: list[str] | None = None,
    aircraft: list[str] | None = None,
    workers: int | None = None,
    command: str = "wingman validate",
) -> dict[str, Any]:
    """Run the validation set and write ``summary.json`` and the HTML report under ``out``."""
    from aircraft.adapter import jsbsim_version
    from reports.build import build_report

    for name in scenarios or []:
        load_scenario(name)  # bad names fail before any work starts
    for name in aircraft or []:
        load_aircraft(name)
    vset = validation_set(quick, scenarios or [], aircraft or [])
    print("stability of the paper scenario", file=sys.stderr)
    stability = stability_result(load_scenario("paper"), simulate_checks=not quick)
    tasks = tasks_for(vset, stability["exact_delay_margin_s"])
    workers = workers or os.cpu_count() or 1
    results = run_tasks(tasks, workers)
    audit = judge(results, vset, stability)
    table4 = {"paper": paper_table4()}
    for plant in ("ideal", *vset.aircraft):
        rows = {}
        for method, name in (("traditional", "traditional"), ("proposed", "paper")):
            key = ("ideal", name) if plant == "ideal" else ("fly", name, plant)
            if key in results:
                s = results[key]["summary"]
                rows[method] = {"iae": s["iae"], "itae": s["itae"], "status": s["status"]}
        table4[plant] = rows
    margins = {
        "lmi_max_tau_s": stability["lmi_max_tau_s"],
        "exact_delay_margin_s": stability["exact_delay_margin_s"],
        "norm_bound_max_tau_s": stability["norm_bound_max_tau_s"],
        "criterion": f"run fails or final error >= {DIVERGED_FRACTION} x initial, "
        f"scenario {vset.margin_scenario}, fixed delay on the control grid",
        "observed": {p: results.get(("margin", p)) for p in ("ideal", *vset.aircraft)},
    }
    runs = {
        "/".join(str(k) for k in key): res["summary"]
        for key, res in results.items()
        if key[0] in ("ideal", "fly", "sweep")
    }
    from importlib.metadata import version

    summary = {
        "wingman_version": version("wingman"),
        "jsbsim_version": jsbsim_version(),
        "command": command,
        "quick": quick,
        "scenarios": list(vset.scenarios),
        "aircraft": list(vset.aircraft),
        "scenario_hashes": {n: scenario_hash(n) for n in vset.scenarios},
        "seeds": {n: load_scenario(n).simulation.seed for n in vset.scenarios},
        "audit": audit,
        "table4": table4,
        "delay_margins": margins,
        "stability": stability,
        "runs": runs,
    }
    out.mkdir(parents=True, exist_ok=True)
    summary = strict(summary)
    write_text_atomic(out / "summary.json", dumps(summary, indent=2))
    save_series(out / "data", results)
    with process_pool(workers) as pool:
        build_report(out, summary, results, vset, pool)
    return summary


def save_series(folder: Path, results: dict) -> None:
    """The run data behind the figures: one compressed ``.npz`` of series per run."""
    folder.mkdir(parents=True, exist_ok=True)
    for key, res in results.items():
        name = "".join(c if c.isalnum() or c in "-_." else "_" for c in "-".join(map(str, key)))
        for label in ("series", "ideal_series"):
            if label in res:
                suffix = "" if label == "series" else "-ideal"
                np.savez_compressed(folder / f"{name}{suffix}.npz", **res[label])
