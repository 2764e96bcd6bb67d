"""``wingman validate``: run the validation set, judge the paper's claims, build the report.

The set is a list of independent tasks run on a pool of processes (one per core): single runs
(the ideal model, each JSBSim aircraft, with the ideal twin alongside), the fidelity ladder of a
scenario on an airframe, paired ensembles for the coupling control, seeded batches for the
stochastic claims, the inner-loop bandwidth sweep; then the margins of every axis and plant and
the validity maps (:mod:`validation.studies.margins`) on the same pool. Each task returns its
metrics and a decimated copy of the series the figures need. The verdicts are computed by
:mod:`validation.studies.audit` from the numbers, by the rules it prints, never typed in.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import os
import pickle
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from wingman.validation.loop import metrics
from wingman.validation.loop.criterion import describe
from wingman.validation.loop.scenario import (
    builtin_aircraft,
    load_aircraft,
    load_scenario,
    paper_table4,
)
from wingman.validation.loop.simulate import Run, simulate
from wingman.validation.output import dumps, strict
from wingman.validation.studies import audit
from wingman.validation.studies.certify import closed_loop, stability_result
from wingman.validation.studies.workers import ResultStore, owned_pool, runner

from wingman.folders import OutputFolder

COUPLING_GAINS = (0.0, 0.1, 0.2, 0.3)
LADDER = ("ideal", "limits", "lag", "pointmass", "jsbsim_calm", "jsbsim")
LADDER_LABELS = {
    "ideal": "ideal",
    "limits": "+ acceleration limits",
    "lag": "+ inner-loop lag",
    "pointmass": "point mass (energy, drag, thrust)",
    "jsbsim_calm": "JSBSim 6-DoF, calm air",
    "jsbsim": "JSBSim with the scenario's gust or turbulence",
}
RUNS = "data/runs"  # every finished task and margin run, kept as it ends (--resume)
PERTURB_M = 5.0  # initial positions of the paired ensembles: normal, this standard deviation
LAW_SCENARIOS = ("paper", "traditional", "gust", "random-delay", "small-signal")
BEYOND = ("lossy", "bursty", "broadcast", "switching", "mixed-fleet", "scale", "gnss")
MANOEUVRES = ("turn", "climb", "speed-change")
LEADER_MODELS = ("constant_velocity", "manoeuvre")
BEYOND_AXIS = {
    "lossy": "loss",
    "bursty": None,
    "broadcast": "broadcast",
    "switching": None,
    "mixed-fleet": None,
    "scale": "count",
    "gnss": None,
}


@dataclass(frozen=True)
class ValidationSet:
    """What ``wingman validate`` runs."""

    scenarios: tuple[str, ...]
    aircraft: tuple[str, ...]
    ladder: tuple[str, ...] = ("paper", "small-signal")
    seeds: int = 10
    ensemble: int = 6
    margin_axes: tuple[str, ...] = (
        "delay",
        "gust",
        "initial-error",
        "coupling",
        "turbulence",
        "turn",
    )
    margin_scenario: str = "small-signal"
    margin_seeds: int = 3
    beyond: tuple[str, ...] = BEYOND
    manoeuvres: tuple[str, ...] = MANOEUVRES
    maps: bool = True
    bandwidth: tuple[float, ...] = (0.5, 1.0, 2.0)
    sweep: bool = True  # the coupling sweep of Figs 12-13
    laws: tuple[str, ...] = ()  # laws flown beside the paper's (``--law``)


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
    chosen = tuple(scenarios) or (
        base if quick else (*base, "no-delay", "gust-x", "gust-formed", "turbulence")
    )
    fleet = tuple(aircraft) or (("c172p",) if quick else tuple(builtin_aircraft()))
    if scenarios:  # the user's scenarios: their runs, without the set's studies
        return ValidationSet(
            chosen,
            fleet,
            ladder=(),
            seeds=3,
            ensemble=0,
            margin_axes=(),
            beyond=(),
            manoeuvres=(),
            maps=False,
            bandwidth=(),
            sweep=False,
        )
    if quick:
        return ValidationSet(
            chosen,
            fleet,
            ladder=("paper",),
            seeds=3,
            ensemble=3,
            margin_axes=("delay", "gust:tail", "gust:head"),
            beyond=(),
            manoeuvres=(),
            maps=False,
            bandwidth=(),
        )
    return ValidationSet(chosen, fleet)


def _summary(run: Run, scenario, span_m: float | None = None) -> dict[str, Any]:
    m = metrics.summary(run, scenario.metrics.settling_fraction, scenario.metrics.observer_fraction)
    m["name"] = scenario.name
    m["description"] = scenario.description
    m["status"] = "failed" if run.failure else "ok"
    m["failure"] = run.failure
    m["initial_error_m"] = float(metrics.position_error_norm(run)[0].max())
    m["safety"] = metrics.safety(run, scenario.build_topology().hops(), scenario.safety, span_m)
    return m


def _plant(plant: str) -> tuple[str, str | None]:
    from wingman.validation.loop.flight import parse_plant

    return parse_plant(plant)


def task_run(name: str, plant: str, overrides: dict) -> dict[str, Any]:
    """One run on a plant (``ideal``, an aircraft on JSBSim, ``pointmass:NAME``).

    On an aircraft plant, the ideal model flies alongside (the scenario adapted to the
    aircraft), with the fidelity metrics between the two.
    """
    s = load_scenario(name, overrides)
    kind, aircraft = _plant(plant)
    if kind == "ideal":
        run = simulate(s)[0]
        return {
            "summary": _summary(run, s),
            "series": metrics.figure_series(run, s.simulation.rate_hz),
        }
    from wingman.validation.loop.flight import adapt_to_aircraft, fidelity, fly

    config = load_aircraft(aircraft)
    flown, ideal = fly(s, config, plant=kind)
    adapted = adapt_to_aircraft(s, config)
    return {
        "summary": {**_summary(flown, adapted, config.span_m), "fidelity": fidelity(flown, ideal)},
        "ideal_summary": _summary(ideal, adapted),
        "series": metrics.figure_series(flown, s.simulation.rate_hz),
        "ideal_series": metrics.figure_series(ideal, s.simulation.rate_hz),
    }


def _brief(run: Run) -> dict[str, Any]:
    m = metrics.summary(run)
    return {
        "iae": float(sum(m["iae"].values())),
        "status": "failed" if run.failure else "ok",
        "failure": run.failure,
        "criterion": m.get("criterion"),
        "final_error_m": m["final_error_m"],
    }


def task_ladder(name: str, aircraft: str) -> dict[str, Any]:
    """The calm rungs of the fidelity ladder for a scenario on an airframe.

    ideal -> + the airframe's acceleration limits -> + its inner-loop lag -> its point mass ->
    JSBSim in calm air (the scenario's gust and turbulence removed); the last rung, JSBSim
    with them, is the scenario's own run (``task_run``).
    """
    from wingman.validation.loop.flight import adapt_to_aircraft, fly_alone
    from wingman.validation.loop.plants import LimitedIdealPlant

    config = load_aircraft(aircraft)
    s = load_scenario(name)
    calm = dataclasses.replace(
        s,
        gust=dataclasses.replace(s.gust, amplitude_mps=0.0, vector_mps=()),
        turbulence=dataclasses.replace(s.turbulence, kind="none"),
    )
    adapted = adapt_to_aircraft(calm, config)
    auth, lag = config.authority, config.gains.lag_s
    rungs = {
        "ideal": simulate(adapted)[0],
        "limits": simulate(adapted, lambda sc, n: LimitedIdealPlant(sc, n, auth, 0.0))[0],
        "lag": simulate(adapted, lambda sc, n: LimitedIdealPlant(sc, n, auth, lag))[0],
        "pointmass": fly_alone(calm, config, "pointmass"),
    }
    disturbed = np.any(s.gust.peak_vector_mps()) or s.turbulence.kind != "none"
    if disturbed:
        rungs["jsbsim_calm"] = fly_alone(calm, config, "jsbsim")
    return {"rungs": {k: _brief(r) for k, r in rungs.items()}, "disturbed": bool(disturbed)}


def task_ensemble(variant: str, plant: str, n: int) -> dict[str, Any]:
    """Paired starts for the coupling control: ``coupled`` (a = 0.3) or ``matched``.

    ``matched`` is a = 0 with each K_i raised to the diagonal of Pi = Theta + a L, which on the
    paper's graph (no cycle among the followers) gives Pi's modes exactly; start k perturbs
    every follower's initial position by a normal draw of ``PERTURB_M`` (seed k), the same for
    both variants.
    """
    base = load_scenario("paper")
    pi = closed_loop(base).pi
    rows = []
    for k in range(n):
        rng = np.random.default_rng(np.random.SeedSequence(1000 + k))
        start = np.array(base.formation.initial_position_m) + rng.normal(0, PERTURB_M, (4, 3))
        ov: dict[str, Any] = {"formation.initial_position_m": start.tolist()}
        if variant == "matched":
            ov.update(
                {"controller.coupling_gain": 0.0, "controller.feedback_gains": np.diag(pi).tolist()}
            )
        s = load_scenario("paper", ov)
        kind, aircraft = _plant(plant)
        if kind == "ideal":
            run = simulate(s)[0]
        else:
            from wingman.validation.loop.flight import fly_alone

            run = fly_alone(s, load_aircraft(aircraft), kind)
        rows.append(_brief(run))
    return {"rows": rows}


def task_seeds(name: str, plant: str, n: int) -> dict[str, Any]:
    """A stochastic scenario over seeds 0..n-1 on one plant: each seed's summary."""
    rows = []
    for seed in range(n):
        rows.append(task_run(name, plant, {"simulation.seed": seed})["summary"])
    return {"rows": rows}


def task_bandwidth(aircraft: str, scale: float) -> dict[str, Any]:
    """The inner loops' bandwidth scaled by ``scale`` (the identification rules): lag and margin.

    The gains of every loop are multiplied by ``scale`` (each loop's bandwidth with it), the
    lag re-measured by the identification's acceleration steps, and the JSBSim delay margin
    found by the margins search; the theory's margin is the double integrator's with that lag.
    """
    import shutil
    import tempfile

    from wingman.aircraft.identify import (
        acceleration_step,
        rise_time_s,
        step_size_mps2,
        write_tables,
    )
    from wingman.controllers.stability import ClosedLoop, exact_delay_margin
    from wingman.validation.loop.scenario import aircraft_path
    from wingman.validation.studies.margins import axis_margin

    config = load_aircraft(aircraft)
    g = config.gains
    scaled = dataclasses.replace(
        g,
        **{
            f.name: getattr(g, f.name) * scale
            for f in dataclasses.fields(g)
            if f.name not in ("lag_s", "sideslip_p", "lift_i")
        },
    )
    rises = []
    for axis in range(3):
        step = step_size_mps2(config, axis)
        t, a = acceleration_step(dataclasses.replace(config, gains=scaled), axis, step)
        rises.append(rise_time_s(t, a, step))
    lag = float(max(rises))
    scaled = dataclasses.replace(scaled, lag_s=round(lag, 3))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{aircraft}.toml"
        shutil.copyfile(aircraft_path(aircraft), path)
        write_tables(path, dataclasses.replace(config, gains=scaled), ("gains",))
        row = {
            **axis_margin("small-signal", {}, str(path), "delay", workers=0),
            "aircraft": aircraft,
        }
    base = closed_loop(load_scenario("small-signal"))
    theory = exact_delay_margin(
        ClosedLoop(base.pi, base.position_gain, base.velocity_gain, lag_s=lag)
    )[0]
    return {"scale": scale, "lag_s": lag, "observed": row, "theory_s": theory}


def primary(vset: ValidationSet) -> str:
    """The aircraft the one-airframe studies fly: the c172p when it is in the set."""
    return "c172p" if "c172p" in vset.aircraft else vset.aircraft[0]


def tasks_for(vset: ValidationSet) -> list[tuple]:
    """Every independent task of the set, as ``(key, function, args)``, longest first."""
    plants = ["ideal", *vset.aircraft]
    first = primary(vset)
    tasks: list[tuple] = [
        (("bandwidth", first, b), task_bandwidth, (first, b)) for b in vset.bandwidth
    ]
    for ac in vset.aircraft:
        tasks += [(("ladder", name, ac), task_ladder, (name, ac)) for name in vset.ladder]
    for p in plants:
        for variant in ("coupled", "matched") if vset.ensemble else ():
            tasks.append((("ensemble", variant, p), task_ensemble, (variant, p, vset.ensemble)))
        for name in ("random-delay", "turbulence"):
            if name in vset.scenarios and not (name == "turbulence" and p == "ideal"):
                tasks.append((("seeds", name, p), task_seeds, (name, p, vset.seeds)))
        for name in vset.scenarios:
            tasks.append((("run", name, p), task_run, (name, p, {})))
        for a in COUPLING_GAINS if vset.sweep else ():
            ov = {"controller.coupling_gain": a}
            tasks.append((("sweep", a, p), task_run, ("paper", p, ov)))
        for name in vset.beyond:
            if p not in ("ideal", first) or (name == "mixed-fleet" and p != first):
                continue  # the ideal model and one airframe (a mixed fleet is its own)
            for obs in ("instant", "delayed"):
                ov = {"network.observer_messages": obs} if name != "mixed-fleet" else {}
                if name == "mixed-fleet" and obs == "delayed":
                    continue
                tasks.append((("beyond", name, p, obs), task_run, (name, p, ov)))
    pm = f"pointmass:{first}"
    for name in vset.beyond:  # the point mass of the same airframe, where it applies
        if name != "mixed-fleet":
            for obs in ("instant", "delayed"):
                ov = {"network.observer_messages": obs}
                tasks.append((("beyond", name, pm, obs), task_run, (name, pm, ov)))
    for name in vset.manoeuvres:  # each plant, with the paper's observers and told the plan
        for p in ("ideal", f"pointmass:{first}", *vset.aircraft):
            for model in LEADER_MODELS:
                ov = {"observer.leader_model": model}
                tasks.append((("manoeuvre", name, p, model), task_run, (name, p, ov)))
    for ac in vset.aircraft:  # how close the point mass comes to JSBSim (issue 14)
        for name in ("paper", "small-signal", "random-delay", "gust"):
            if name in vset.scenarios:
                pm = f"pointmass:{ac}"
                tasks.append((("run", name, pm), task_run, (name, pm, {})))
    for law in vset.laws:  # the user's laws beside the paper's: ideal and the first aircraft
        for p in ("ideal", first):
            for name in LAW_SCENARIOS:
                ov = {"controller.law": law}
                tasks.append((("law", law, name, p), task_run, (name, p, ov)))
    return tasks


def _run_task(fn, args: tuple) -> tuple[dict, float]:
    start = time.perf_counter()
    result = fn(*args)
    return result, time.perf_counter() - start


def run_tasks(tasks: list[tuple], workers: int, store: ResultStore | None = None) -> dict:
    """Run tasks on the runner's process pool, with progress and ETA on stderr.

    With a ``store`` each finished task is kept as it ends (and, on ``--resume``, taken from
    it instead of run again).
    """
    results: dict = {}
    start = time.perf_counter()
    calls = [(fn, args) for _, fn, args in tasks]
    with runner(workers, None, store) as pool:
        for i, task in enumerate(pool.imap(_run_task, calls), 1):
            key = tasks[task.index][0]
            results[key], took = task.result()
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


def margins_and_maps(
    vset: ValidationSet, workers: int, exact_s: float, store: ResultStore | None = None
) -> dict[str, Any]:
    """Every axis on every plant, and the validity maps, on one pool (``wingman margins``)."""
    from wingman.validation.studies.margins import Job, parse_axes, run_jobs

    s = load_scenario(vset.margin_scenario)
    plants = ["ideal", *vset.aircraft]
    axes = parse_axes(list(vset.margin_axes), s, exact_s)
    jobs = [
        Job(a, p) for a in axes for p in plants if not (a.name == "turbulence" and p == "ideal")
    ]
    map_rows: list[tuple[str, str, float]] = []
    if vset.maps:
        rate = s.simulation.rate_hz
        for p in ["ideal", primary(vset)]:
            for f in (0.0, 0.3, 0.6, 0.9, 1.2):
                tau = round(f * exact_s * rate) / rate
                base = (("delay.kind", "fixed"), ("delay.tau_s", tau))
                for text in ("gust:tail=0:30:2", "initial-error=0:4:0.25"):
                    jobs.append(Job(parse_axes([text], s, exact_s)[0], p, base))
                    map_rows.append((p, text.split("=")[0], tau))
    for name in vset.beyond:
        axis = BEYOND_AXIS.get(name)
        if axis:
            for p in ("ideal", primary(vset)):
                # formations up to 64 followers on the ideal model, 16 on JSBSim (17 FDMs)
                text = "count=1:16" if axis == "count" and p != "ideal" else axis
                jobs.append(Job(parse_axes([text], s, exact_s)[0], p))
    rows = run_jobs(vset.margin_scenario, s, jobs, workers, None, vset.margin_seeds, store=store)
    margins = [r for r in rows if "at" not in r]
    maps = [r for r in rows if "at" in r]
    return {"rows": margins, "maps": maps}


def lag_theory(aircraft: tuple[str, ...]) -> dict[str, Any]:
    """The double integrator with each airframe's identified lag: exact margin and LMI."""
    from wingman.controllers.stability import (
        ClosedLoop,
        discrete_delay_margin,
        exact_delay_margin,
        lmi_wirtinger_max_tau,
    )

    base = closed_loop(load_scenario("small-signal"))
    out = {}
    for ac in aircraft:
        lag = load_aircraft(ac).gains.lag_s
        loop = ClosedLoop(base.pi, base.position_gain, base.velocity_gain, lag_s=lag)
        exact, omega, _ = exact_delay_margin(loop)
        lmi, _, _ = lmi_wirtinger_max_tau(loop, exact)
        discrete = discrete_delay_margin(loop, 1 / 60)
        out[ac] = {
            "lag_s": lag,
            "exact_s": exact,
            "crossing_rad_s": omega,
            "lmi_wirtinger_s": lmi,
            "discrete_s": discrete.margin_s,
        }
    return out


def predictions(results: dict, vset: ValidationSet, theory: dict) -> list[dict[str, Any]]:
    """Predicted against measured: decay rates, and the gust's peak error (formed up)."""
    from wingman.controllers.response import decay_rate_per_s
    from wingman.controllers.stability import ClosedLoop

    def lagged(loop: ClosedLoop, plant: str) -> ClosedLoop:
        lag = 0.0 if plant == "ideal" else theory[plant]["lag_s"]
        return ClosedLoop(loop.pi, loop.position_gain, loop.velocity_gain, lag_s=lag)

    rows = []
    base = closed_loop(load_scenario("paper"))
    for name in ("paper", "small-signal"):
        for p in ("ideal", *vset.aircraft):
            res = results.get(("run", name, p))
            if res is None:
                continue
            loop = lagged(base, p)
            crit = res["summary"].get("criterion") or {}
            rows.append(
                {
                    "quantity": "decay rate (1/s)",
                    "scenario": name,
                    "plant": p,
                    "predicted": decay_rate_per_s(loop, 0.2),
                    "measured": measured_decay_rate(res["series"]),
                    "late_window_rate": crit.get("growth_rate_per_s"),
                }
            )
    for a in COUPLING_GAINS if vset.sweep else ():  # the decay rate against the coupling gain
        coupled = closed_loop(load_scenario("paper", {"controller.coupling_gain": a}))
        for p in ("ideal", *vset.aircraft):
            res = results.get(("sweep", a, p))
            if res is None:
                continue
            loop = lagged(coupled, p)
            rows.append(
                {
                    "quantity": f"decay rate (1/s), a = {a:g}",
                    "scenario": "paper",
                    "plant": p,
                    "predicted": decay_rate_per_s(loop, 0.2),
                    "measured": measured_decay_rate(res["series"]),
                }
            )
    from wingman.controllers.response import disturbance_response, one_minus_cosine_rate_mps2

    s = load_scenario("gust-formed")
    g, peak = s.gust, s.gust.peak_vector_mps()
    t = np.arange(round(s.simulation.horizon_s * 240) + 1) / 240
    w_dot = one_minus_cosine_rate_mps2(t, float(np.linalg.norm(peak)), g.start_s, g.duration_s)
    accel = w_dot[:, None] * peak / np.linalg.norm(peak)
    for p in ("ideal", *vset.aircraft):
        res = results.get(("run", "gust-formed", p))
        if res is None:
            continue
        lag = 0.0 if p == "ideal" else theory[p]["lag_s"]
        loop = ClosedLoop(base.pi, base.position_gain, base.velocity_gain, lag_s=lag)
        # the zero-order hold of the 60 Hz loop acts as half a sample of extra delay
        pred = disturbance_response(loop, s.nominal_tau_s() + 0.5 * s.dt_s, t, accel)
        sm = res["summary"]
        rows.append(
            {
                "quantity": "gust peak error (m)",
                "scenario": "gust-formed",
                "plant": p,
                "predicted": pred.peak_position_error_m,
                "measured": None if sm["status"] == "failed" else sm["max_error_m"],
                "status": sm["status"],
            }
        )
    return rows


def measured_decay_rate(series: dict) -> float | None:
    """The decay rate of a run's largest position error, fitted where it is exponential.

    A least-squares fit of ``ln e(t)`` (``e = max_i |sigma_i,p|``) over the stretch from the
    first time ``e`` falls below 50 % of its start to the first time it falls below 5 % (or the
    end of the run): past the start's saturated transient, before the floor an aircraft's
    loops leave (about 1 % of the small-signal errors).
    """
    t, e = series["t_s"], np.asarray(series["err_m"]).max(axis=1)
    if len(t) < 3 or e[0] <= 0:
        return None
    half = np.flatnonzero(e < 0.5 * e[0])
    if not half.size:
        return None
    low = np.flatnonzero(e < 0.05 * e[0])
    end = low[0] if low.size and low[0] > half[0] + 2 else len(e)
    sel = slice(half[0], end)
    if end - half[0] < 3:
        return None
    return float(np.polyfit(t[sel], np.log(np.maximum(e[sel], 1e-12)), 1)[0])


def judge(
    results: dict, vset: ValidationSet, stability: dict, margins: dict, theory: dict
) -> list[dict[str, Any]]:
    """The claims audit: one row per plant-dependent claim, one cell per plant."""
    plants = ["ideal", *vset.aircraft]

    def run(name: str, p: str) -> dict | None:
        res = results.get(("run", name, p))
        return None if res is None else res["summary"]

    def ideal_twin(name: str, p: str) -> dict | None:
        res = results.get(("run", name, p))
        return None if res is None else res.get("ideal_summary", res["summary"])

    def join(p: str) -> dict | None:
        if p == "ideal" or run("paper", p) is None:
            return None
        s = load_scenario("paper")
        err = np.array(s.formation.initial_position_m) - s.leader_initial()[:3] - s.offsets()[:, :3]
        config = load_aircraft(p)
        v = np.array(s.leader.velocity_mps) / np.linalg.norm(s.leader.velocity_mps)
        return audit.min_join_time(err, v * config.trim.speed_mps, audit.join_limits(config))

    def ens(variant: str, p: str) -> list | None:
        res = results.get(("ensemble", variant, p))
        return None if res is None else res["rows"]

    def seeded(name: str, p: str) -> list | None:
        res = results.get(("seeds", name, p))
        return None if res is None else res["rows"]

    def margin_rows(axis: str, p: str) -> list[dict]:
        return [r for r in margins["rows"] if r["axis"] == axis and (r["aircraft"] or "ideal") == p]

    def span(p: str) -> float:
        return load_scenario("paper").safety.span_m if p == "ideal" else load_aircraft(p).span_m

    rows = [
        (
            "observer",
            "Observer converges within 3 s (Fig. 11)",
            lambda p: audit.observer(run("observer-zero", p)),
        ),
        (
            "convergence",
            "The formation converges (Figs 8-10)",
            lambda p: audit.convergence(run("paper", p), ideal_twin("paper", p), join(p)),
        ),
        (
            "coupling",
            "Coupling accelerates convergence (Figs 12-13, Table 4), against the "
            "gain-matched baseline",
            lambda p: audit.coupling(ens("coupled", p), ens("matched", p)),
        ),
        (
            "delay_aware",
            "Delay-aware law holds the formation at tau = 0.2 s; delay-unaware fails (Fig. 14)",
            lambda p: audit.delay_aware(run("paper", p), run("delay-unaware", p)),
        ),
        (
            "gust",
            "Smooth convergence under the 1-cosine gust (Figs 16-17)",
            lambda p: audit.gust(run("gust", p), margin_rows("gust", p)),
        ),
        (
            "random_delay",
            "Smooth convergence under random delay 0.15-0.25 s (Figs 18-19)",
            lambda p: audit.seeded(seeded("random-delay", p), span(p)),
        ),
        (
            "turbulence",
            "Beyond the paper: the formation held in MIL-spec turbulence (scenario turbulence)",
            lambda p: audit.seeded(seeded("turbulence", p), span(p)),
        ),
        (
            "delay_margin",
            "The guarantee holds up to the certified delay (Eq. 25)",
            lambda p: audit.delay_margin(
                next(iter(margin_rows("delay", p)), None),
                stability["lmi_max_tau_s"],
                theory.get(p),
            ),
        ),
    ]
    return [
        {
            "claim": claim,
            "statement": text,
            "rule": audit.RULES[claim],
            "cells": {p: cell(p) for p in plants},
        }
        for claim, text, cell in rows
    ]


def law_rows(results: dict, vset: ValidationSet) -> list[dict[str, Any]]:
    """The claims audit rows of the user's laws (``--law``), judged by the same rules."""
    rows = []
    plants = ["ideal", *vset.aircraft]

    def run(law: str, name: str, p: str) -> dict | None:
        res = results.get(("law", law, name, p))
        return None if res is None else res["summary"]

    def twin(law: str, name: str, p: str) -> dict | None:
        res = results.get(("law", law, name, p))
        return None if res is None else res.get("ideal_summary", res["summary"])

    for law in vset.laws:
        for claim, text, cell in (
            (
                "convergence",
                "The formation converges (Figs 8-10)",
                lambda p, law=law: audit.convergence(
                    run(law, "paper", p), twin(law, "paper", p), None
                ),
            ),
            (
                "gust",
                "Smooth convergence under the 1-cosine gust (Figs 16-17)",
                lambda p, law=law: audit.gust(run(law, "gust", p), []),
            ),
            (
                "random_delay",
                "Smooth convergence under random delay (Figs 18-19, seed 0)",
                lambda p, law=law: audit.seeded(
                    [r] if (r := run(law, "random-delay", p)) else None, 11.0
                ),
            ),
        ):
            rows.append(
                {
                    "claim": claim,
                    "law": law,
                    "statement": f"[{law}] {text}",
                    "rule": audit.RULES[claim],
                    "cells": {p: cell(p) for p in plants},
                }
            )
    return rows


def theory_table(stability: dict) -> list[dict[str, Any]]:
    """The plant-independent claims, once: the certificates and bounds of the ideal loop."""
    s = stability
    return [
        {
            "claim": "LMI certifies tau = 0.2 s (Eq. 25, Jensen)",
            "value_s": s["lmi_max_tau_s"],
            "verdict": "holds" if s["lmi_certifies_tau"] else "fails",
        },
        {
            "claim": "Wirtinger LMI (Seuret and Gouaisbaut 2013)",
            "value_s": s["lmi_wirtinger_max_tau_s"],
            "verdict": "holds",
        },
        {
            "claim": "Random delay 0.15-0.25 s certified (interval LMI, no rate bound)",
            "value_s": s["lmi_interval_max_tau_s"],
            "verdict": "holds" if s["lmi_interval_certifies_range"] else "fails",
        },
        {
            "claim": "Eq. 26-27 admits tau = 0.2 s with the certificate's Q, R",
            "value_s": s["norm_bound_max_tau_s"],
            "verdict": "holds" if s["norm_bound_max_tau_s"] >= 0.2 else "fails",
        },
    ]


def ladder_rows(results: dict, vset: ValidationSet) -> list[dict[str, Any]]:
    """The fidelity ladder per scenario and airframe (rungs of :data:`LADDER`)."""
    rows = []
    for name in vset.ladder:
        for ac in vset.aircraft:
            lad, full = results.get(("ladder", name, ac)), results.get(("run", name, ac))
            if lad is None or full is None:
                continue
            s = full["summary"]
            rungs = dict(lad["rungs"])
            top = {
                "iae": float(sum(s["iae"].values())),
                "status": s["status"],
                "failure": s["failure"],
                "criterion": s.get("criterion"),
            }
            if lad["disturbed"]:
                rungs["jsbsim"] = top
                names = LADDER
            else:
                rungs["jsbsim_calm"] = top
                names = LADDER[:-1]
            row = audit.ladder_row(rungs, names)
            rows.append({"scenario": name, "aircraft": ac, "rungs": list(names), **row})
    return rows


def validate(
    out: Path | OutputFolder,
    quick: bool = False,
    scenarios: list[str] | None = None,
    aircraft: list[str] | None = None,
    workers: int | None = None,
    command: str = "wingman validate",
    laws: tuple[str, ...] = (),
    resume: bool = False,
) -> dict[str, Any]:
    """Run the validation set and write ``summary.json`` and the HTML report under ``out``.

    ``laws`` are flown beside the paper's (on the ideal model and the first aircraft), with
    their rows in the claims audit and Table 4. Every finished task and margin run is kept in
    ``out/data/runs/`` as it ends, until the report is written; after an interrupt, ``resume``
    takes them from there instead of running them again.
    """
    folder = out if isinstance(out, OutputFolder) else OutputFolder(out)
    out = folder.root
    store = ResultStore(folder.folder(RUNS), resume)
    from wingman.aircraft.adapter import jsbsim_version
    from wingman.reports.build import build_report

    for name in scenarios or []:
        load_scenario(name)  # bad names fail before any work starts
    for name in aircraft or []:
        load_aircraft(name)
    vset = dataclasses.replace(validation_set(quick, scenarios or [], aircraft or []), laws=laws)
    started = time.perf_counter()
    tasks = tasks_for(vset)
    for name in {args[0] for _, fn, args in tasks if fn in (task_run, task_seeds, task_ladder)}:
        load_scenario(name)  # every scenario of the set loads before any work starts
    print("stability of the paper scenario", file=sys.stderr)
    stability = stability_result(load_scenario("paper"), simulate_checks=not quick)
    theory = lag_theory(vset.aircraft)
    workers = workers or os.cpu_count() or 1
    results = run_tasks(tasks, workers, store)
    folder.write_bytes("data/results.pickle", pickle.dumps(results))  # for a later failure
    print("margins of every axis and plant", file=sys.stderr)
    exact_s = stability["exact_delay_margin_s"]
    margins = (
        margins_and_maps(vset, workers, exact_s, store)
        if vset.margin_axes
        else {"rows": [], "maps": []}
    )
    table4 = {"paper": paper_table4()}
    for plant in ("ideal", *vset.aircraft):
        rows = {}
        for method, name in (("traditional", "traditional"), ("proposed", "paper")):
            res = results.get(("run", name, plant))
            if res is not None:
                s = res["summary"]
                rows[method] = {
                    "iae": s["iae"],
                    "itae": s["itae"],
                    "status": s["status"],
                    "failure": s["failure"],
                }
        table4[plant] = rows
        for law in vset.laws:
            for method, name in (("traditional", "traditional"), ("proposed", "paper")):
                res = results.get(("law", law, name, plant))
                if res is not None:
                    s = res["summary"]
                    rows[f"{method} ({law})"] = {
                        "iae": s["iae"],
                        "itae": s["itae"],
                        "status": s["status"],
                        "failure": s["failure"],
                    }
    crit = load_scenario("paper").criterion
    summary = {
        "wingman_version": version_of("wingman"),
        "jsbsim_version": jsbsim_version(),
        "command": command,
        "quick": quick,
        "scenarios": list(vset.scenarios),
        "aircraft": list(vset.aircraft),
        "scenario_hashes": {n: scenario_hash(n) for n in vset.scenarios},
        "seeds": {n: load_scenario(n).simulation.seed for n in vset.scenarios},
        "criterion": describe(crit),
        "tolerance": {
            "m": crit.tolerance_m,
            "spans": {ac: crit.tolerance_m / load_aircraft(ac).span_m for ac in vset.aircraft},
        },
        "audit": judge(results, vset, stability, margins, theory) + law_rows(results, vset),
        "theory": theory_table(stability),
        "table4": table4,
        "delay_margins": {
            "exact_delay_margin_s": exact_s,
            "discrete_delay_margin_s": stability["discrete_delay_margin_s"],
            "lmi_max_tau_s": stability["lmi_max_tau_s"],
            "lmi_wirtinger_max_tau_s": stability["lmi_wirtinger_max_tau_s"],
            "norm_bound_max_tau_s": stability["norm_bound_max_tau_s"],
            "lag_theory": theory,
            "observed": {
                (r["aircraft"] or "ideal"): r for r in margins["rows"] if r["axis"] == "delay"
            },
        },
        "margins": margins["rows"],
        "margins_scenario": vset.margin_scenario,
        "validity_maps": margins["maps"],
        "gap_decomposition": ladder_rows(results, vset),
        "ladder_labels": LADDER_LABELS,
        "predicted_vs_measured": predictions(results, vset, theory),
        "bandwidth_sweep": [results[k] for k in sorted(results, key=str) if k[0] == "bandwidth"],
        "beyond_the_paper": beyond_rows(results, vset, margins["rows"]),
        "manoeuvres": manoeuvre_rows(results, vset, margins["rows"]),
        "stability": stability,
        "runs": {
            "/".join(str(k) for k in key): res["summary"]
            for key, res in results.items()
            if key[0] in ("run", "sweep", "beyond")
        },
        "elapsed_s": time.perf_counter() - started,
    }
    summary = strict(summary)
    folder.write_text("summary.json", dumps(summary, indent=2))
    save_series(folder, results)
    with owned_pool(workers) as pool:
        build_report(out, summary, results, vset, pool)
    store.clear()  # finished: the kept runs were for a resume (results.pickle has them all)
    return summary


def beyond_rows(results: dict, vset: ValidationSet, margin_rows: list[dict]) -> list[dict]:
    """Beyond the paper: each scenario per plant, with the paper's and delayed observers."""
    from wingman.controllers.network import spanning_tree_over_dwells

    rows = []
    for name in vset.beyond:
        s = load_scenario(name)
        dwells = (
            spanning_tree_over_dwells(
                [(t, topo.adjacency, topo.pinning) for t, topo in s.graphs()],
                s.simulation.horizon_s,
            )
            if s.topology.schedule
            else None
        )
        for p in ("ideal", f"pointmass:{primary(vset)}", *vset.aircraft):
            cells = {}
            for obs in ("instant", "delayed"):
                res = results.get(("beyond", name, p, obs))
                if res is not None:
                    sm = res["summary"]
                    cells[obs] = {
                        "criterion": sm.get("criterion"),
                        "status": sm["status"],
                        "failure": sm["failure"],
                        "final_error_m": sm["final_error_m"],
                    }
            if not cells:
                continue
            axis = BEYOND_AXIS.get(name)
            margin = next(
                (
                    r
                    for r in margin_rows
                    if axis and r["axis"] == axis and (r["aircraft"] or "ideal") == p
                ),
                None,
            )
            rows.append(
                {
                    "scenario": name,
                    "plant": p,
                    "observers": cells,
                    "axis": axis,
                    "margin": margin,
                    "spanning_tree": dwells,
                }
            )
    return rows


def manoeuvre_rows(results: dict, vset: ValidationSet, margin_rows: list[dict]) -> list[dict]:
    """Leader manoeuvres per plant, with the constant-velocity and the manoeuvre observer.

    Each cell: the verdict, the largest error over the criterion's window and the final
    error; the turn's row carries the plant's turn-rate margin.
    """
    rows = []
    for name in vset.manoeuvres:
        for p in ("ideal", f"pointmass:{primary(vset)}", *vset.aircraft):
            cells = {}
            for model in LEADER_MODELS:
                res = results.get(("manoeuvre", name, p, model))
                if res is not None:
                    sm = res["summary"]
                    crit = sm.get("criterion") or {}
                    cells[model] = {
                        "criterion": crit,
                        "status": sm["status"],
                        "failure": sm["failure"],
                        "window_max_error_m": crit.get("window_max_error_m"),
                        "final_error_m": sm["final_error_m"],
                    }
            if not cells:
                continue
            margin = next(
                (
                    r
                    for r in margin_rows
                    if name == "turn" and r["axis"] == "turn" and (r["aircraft"] or "ideal") == p
                ),
                None,
            )
            rows.append({"scenario": name, "plant": p, "observers": cells, "margin": margin})
    return rows


def version_of(package: str) -> str:
    """The installed version of a package."""
    from importlib.metadata import version

    return version(package)


def save_series(folder: OutputFolder, results: dict) -> None:
    """The run data behind the figures: one compressed ``data/NAME.npz`` of series per run."""
    for key, res in results.items():
        name = "".join(c if c.isalnum() or c in "-_." else "_" for c in "-".join(map(str, key)))
        for label in ("series", "ideal_series"):
            if label in res:
                suffix = "" if label == "series" else "-ideal"
                buf = io.BytesIO()
                np.savez_compressed(buf, **res[label])
                folder.write_bytes(f"data/{name}{suffix}.npz", buf.getvalue())
