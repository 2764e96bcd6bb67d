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
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from wingman.validation import progress
from wingman.validation.loop import metrics
from wingman.validation.loop.criterion import TOLERANCE_FACTORS, describe
from wingman.validation.loop.scenario import (
    builtin_aircraft,
    load_aircraft,
    load_scenario,
    paper_table4,
)
from wingman.validation.loop.simulate import Run, simulate
from wingman.validation.output import dumps, strict
from wingman.validation.progress import Progress
from wingman.validation.provenance import environment
from wingman.validation.studies import audit
from wingman.validation.studies.cache import ResultCache
from wingman.validation.studies.certify import closed_loop, stability_result
from wingman.validation.studies.margins import SCAN_POINTS, SMALL_ERRORS
from wingman.validation.studies.workers import deferred_interrupts, owned_pool, runner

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
    ensemble: int = 20  # random starts per distribution of the coupling claim, ideal model
    ensemble_aircraft: int = 10  # the same on the first aircraft (JSBSim)
    margin_axes: tuple[str, ...] = (
        "delay",
        "stability",
        "gust",
        "initial-error",
        "coupling",
        "turbulence",
        "turbulence-wind",  # for an airframe that flies below 2000 ft (the Aerosonde)
        "turn",
    )
    margin_scenario: str = "small-signal"
    margin_seeds: int = 10  # per stochastic point (margins.STOCHASTIC_SEEDS)
    beyond: tuple[str, ...] = BEYOND
    manoeuvres: tuple[str, ...] = MANOEUVRES
    maps: bool = True
    bandwidth: tuple[float, ...] = (0.5, 1.0, 2.0)
    sweep: bool = True  # the coupling sweep of Figs 12-13
    laws: tuple[str, ...] = ()  # laws flown beside the paper's (``--law``)
    string_delays: tuple[float, ...] = (1.8, 1.9, 2.0)  # scale's chain: below, near, past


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
    default = tuple(n for n in builtin_aircraft() if load_aircraft(n).validate)
    fleet = tuple(aircraft) or (("c172p",) if quick else default)
    if scenarios:  # the user's scenarios: their runs, without the set's studies
        return ValidationSet(
            chosen,
            fleet,
            ladder=(),
            seeds=3,
            ensemble=0,
            ensemble_aircraft=0,
            margin_axes=(),
            beyond=(),
            manoeuvres=(),
            maps=False,
            bandwidth=(),
            sweep=False,
            string_delays=(),
        )
    if quick:
        return ValidationSet(
            chosen,
            fleet,
            ladder=("paper",),
            seeds=3,
            ensemble=4,
            ensemble_aircraft=3,
            margin_axes=("delay", "stability", "gust:tail", "gust:head"),
            beyond=(),
            manoeuvres=(),
            maps=False,
            bandwidth=(),
            string_delays=(),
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


def _same_run(name: str, overrides: dict, scenarios) -> tuple[str, dict]:
    """``(name, overrides)``, or a scenario of ``scenarios`` that flies the same run, ``{}``.

    The coupling sweep's a = 0 is ``traditional``, its a = 0.3 ``paper``: given as the set's
    runs, they are flown once (:func:`run_tasks` runs a task once, however many keys ask it).
    """

    def bare(s):
        return dataclasses.replace(s, name="", description="")

    run = bare(load_scenario(name, overrides))
    same = [n for n in scenarios if bare(load_scenario(n)) == run]
    return (same[0], {}) if same else (name, overrides)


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
    unlimited = dataclasses.replace(
        auth,
        **{f.name: math.inf for f in dataclasses.fields(auth) if f.name.endswith("_mps2")},
    )
    unlimited = dataclasses.replace(unlimited, along_track_min_mps2=-math.inf)
    rungs = {
        "ideal": simulate(adapted)[0],
        "limits": simulate(adapted, lambda p: LimitedIdealPlant(p, auth, 0.0))[0],
        "lag": simulate(adapted, lambda p: LimitedIdealPlant(p, auth, lag))[0],
        "lag_alone": simulate(adapted, lambda p: LimitedIdealPlant(p, unlimited, lag))[0],
        "pointmass": fly_alone(calm, config, "pointmass"),
    }
    disturbed = np.any(s.gust.peak_vector_mps()) or s.turbulence.kind != "none"
    if disturbed:
        rungs["jsbsim_calm"] = fly_alone(calm, config, "jsbsim")
    return {"rungs": {k: _brief(r) for k, r in rungs.items()}, "disturbed": bool(disturbed)}


START_SPREAD_M = {  # the random starts of the coupling claim: normal about the Table 2 slots
    "near": (20.0, 20.0, 20.0),
    "far": (100.0, 100.0, 50.0),
}
COUPLING_CONTROLS = ("coupled", "traditional", "matched")


def ensemble_start(base, spread: str, k: int) -> list[list[float]]:
    """Start ``k`` of a distribution of :data:`START_SPREAD_M`: the slots plus a normal draw.

    The same start for every variant (paired), seeded by the distribution and ``k``.
    """
    seed = (list(START_SPREAD_M).index(spread), k)
    rng = np.random.default_rng(np.random.SeedSequence([2000, *seed]))
    slots = base.leader_initial()[:3] + base.offsets()[:, :3]
    return (slots + rng.normal(0.0, START_SPREAD_M[spread], slots.shape)).tolist()


def task_ensemble(variant: str, plant: str, n: int, spread: str = "near") -> dict[str, Any]:
    """Paired random starts for the coupling claim under one control.

    ``coupled`` is the paper's a = 0.3; ``traditional`` the paper's own control, a = 0 with the
    same K (Eq. 9); ``matched`` a = 0 with each K_i raised to the diagonal of Pi = Theta + a L,
    which on the paper's graph (no cycle among the followers) gives Pi's modes exactly. Start
    ``k`` is :func:`ensemble_start` of ``spread``, the same for every variant.
    """
    from wingman.validation.loop.flight import fly_runs

    base = load_scenario("paper")
    pi = closed_loop(base).pi
    control: dict[str, Any] = {}
    if variant in ("matched", "traditional"):
        control["controller.coupling_gain"] = 0.0
    if variant == "matched":
        control["controller.feedback_gains"] = np.diag(pi).tolist()
    runs = [
        load_scenario(
            "paper", {**control, "formation.initial_position_m": ensemble_start(base, spread, k)}
        )
        for k in range(n)
    ]
    flown = fly_runs(runs, plant, logs=False)  # they differ in their starts only; summaries
    return {"rows": [_brief(run) for run in flown]}


def task_string(tau_s: float) -> dict[str, Any]:
    """String stability on ``scale`` (16 followers, a chain): one transient passed down it.

    Only the first follower starts off its slot (20 m per axis), on the ideal model, for 300 s;
    the amplification of its error to the last follower's (L2 over the run) against the
    chain's linear prediction (its cascade applied to the first follower's measured error) and
    the cascade's peak gain, which bounds it.
    """
    from wingman.controllers.string_stability import (
        cascade_peak,
        chain_amplification,
        chain_path,
        predicted_chain_response,
    )

    base = load_scenario(
        "scale",
        {
            "formation.initial_error_m": 0.0,
            "delay.tau_s": tau_s,
            "simulation.horizon_s": 300.0,
            "criterion.cap_s": 300.0,
        },
    )
    start = np.array(base.formation.initial_position_m)
    start[0] += 20.0
    s = dataclasses.replace(
        base, formation=dataclasses.replace(base.formation, initial_position_m=start.tolist())
    )
    run = simulate(s)[0]
    loop = closed_loop(s)
    path = chain_path(loop)
    err = run.sigma[..., :3]
    predicted = predicted_chain_response(loop, tau_s, path, err[:, path[0]], s.dt_s)
    l2 = float(np.sqrt(np.sum(predicted**2) * s.dt_s))
    first = float(np.sqrt(np.sum(err[:, path[0]] ** 2) * s.dt_s))
    peak, w = cascade_peak(loop, tau_s, path)
    return {
        "tau_s": tau_s,
        "measured_l2_gain": chain_amplification(err, path, s.dt_s),
        "predicted_l2_gain": l2 / first,
        "peak_gain_bound": peak,
        "peak_rad_s": w,
        "followers": len(path),
    }


def task_channels(aircraft: str) -> dict[str, Any]:
    """An airframe's inner-loop channels identified at two step sizes, and what they predict.

    The exact delay margin of ``small-signal``'s loop (Eq. 13) with the identified channels
    in it (:mod:`wingman.validation.studies.channels`), at each step size: the stability
    boundary a linear theory of this airframe predicts.
    """
    from wingman.validation.studies.channels import AMPLITUDES, channel_margin, identify_channels

    fits = identify_channels(load_aircraft(aircraft))
    loop = closed_loop(load_scenario("small-signal"))
    margins = {
        f"{k:g}": channel_margin(
            loop.pi,
            loop.position_gain,
            loop.velocity_gain,
            {c: f[f"{k:g}"] for c, f in fits.items()},
        )
        for k in AMPLITUDES
    }
    return {"aircraft": aircraft, "channels": fits, "margins": margins}


def string_margin(name: str) -> dict[str, Any]:
    """A scenario's string-stability entry, as ``wingman stability`` gives it."""
    from wingman.controllers.stability import exact_delay_margin
    from wingman.controllers.string_stability import string_result

    s = load_scenario(name)
    loop = closed_loop(s)
    return string_result(loop, s.delay.tau_s, exact_delay_margin(loop)[0])


def task_seeds(name: str, plant: str, n: int, flown: int | None = None) -> dict[str, Any]:
    """A stochastic scenario over seeds 0..n-1 on one plant: each seed's summary.

    The summaries the audit reads (:func:`audit.seeded`): an aircraft's seeds fly without
    their ideal twin, figure series or logs. ``flown``: a seed the scenario's own run task
    flies (its page), not flown again (:func:`seed_rows` puts that run's summary in its place).
    """
    from wingman.validation.loop.flight import adapt_to_aircraft, fly_alone

    kind, aircraft = _plant(plant)
    config = None if kind == "ideal" else load_aircraft(aircraft)
    rows, seeds = [], [seed for seed in range(n) if seed != flown]
    for seed in seeds:
        s = load_scenario(name, {"simulation.seed": seed})
        if config is None:
            rows.append(_summary(simulate(s)[0], s))
        else:
            run = fly_alone(s, config, kind, logs=False)
            rows.append(_summary(run, adapt_to_aircraft(s, config), config.span_m))
    return {"rows": rows, "seeds": seeds, "flown": flown}


def seed_rows(results: dict, name: str, plant: str) -> list[dict] | None:
    """The summaries of ``task_seeds``, seed by seed, with the run task's in the seed it flew.

    None while either is missing (a task that failed).
    """
    got, own = results.get(("seeds", name, plant)), results.get(("run", name, plant))
    if got is None or (got["flown"] is not None and own is None):
        return None
    rows = dict(zip(got["seeds"], got["rows"], strict=True))
    if got["flown"] is not None:
        rows[got["flown"]] = own["summary"]
    return [rows[k] for k in sorted(rows)]


def task_bandwidth(aircraft: str, scale: float) -> dict[str, Any]:
    """The inner loops' bandwidth scaled by ``scale`` (the identification rules): lag and margin.

    The gains of every loop are multiplied by ``scale`` (each loop's bandwidth with it), the
    lag re-measured by the identification's acceleration steps, and the JSBSim stability
    boundary (the delay at which small errors grow) found by the margins search; the theory's
    margin is the double integrator's with that lag, a stability prediction.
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
            # the point mass knows nothing of the scaled loops: JSBSim alone
            **axis_margin("small-signal", {}, str(path), "stability", workers=0, guided=False),
            "aircraft": aircraft,
        }
    base = closed_loop(load_scenario("small-signal"))
    theory = exact_delay_margin(
        ClosedLoop(base.pi, base.position_gain, base.velocity_gain, lag_s=lag)
    )[0]
    from wingman.validation.studies.channels import channel_margin, identify_channels

    fits = identify_channels(dataclasses.replace(config, gains=scaled))
    channels = channel_margin(
        base.pi, base.position_gain, base.velocity_gain, {c: f["0.5"] for c, f in fits.items()}
    )
    return {
        "aircraft": aircraft,
        "scale": scale,
        "lag_s": lag,
        "observed": row,
        "theory_s": theory,
        "channel_theory_s": channels["margin_s"],
    }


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
    tasks += [(("string", tau), task_string, (tau,)) for tau in vset.string_delays]
    tasks += [(("channels", ac), task_channels, (ac,)) for ac in vset.aircraft]
    gain, gains = "controller.coupling_gain", COUPLING_GAINS if vset.sweep else ()
    sweep = {a: _same_run("paper", {gain: a}, vset.scenarios) for a in gains}
    for p in plants:
        n_starts = vset.ensemble if p == "ideal" else vset.ensemble_aircraft
        for variant in COUPLING_CONTROLS if n_starts and (p == "ideal" or p == first) else ():
            for spread in START_SPREAD_M:
                key = ("ensemble", variant, p, spread)
                tasks.append((key, task_ensemble, (variant, p, n_starts, spread)))
        for name in ("random-delay", "turbulence"):
            if name in vset.scenarios and not (name == "turbulence" and p == "ideal"):
                own = load_scenario(name).simulation.seed  # its run task flies it
                args = (name, p, vset.seeds, own if own < vset.seeds else None)
                tasks.append((("seeds", name, p), task_seeds, args))
        for name in vset.scenarios:
            tasks.append((("run", name, p), task_run, (name, p, {})))
        for a in gains:
            name, ov = sweep[a]
            tasks.append((("sweep", a, p), task_run, (name, p, ov)))
        for name in vset.beyond:
            if p not in ("ideal", first) or (name == "mixed-fleet" and p != first):
                continue  # the ideal model and one airframe (a mixed fleet is its own)
            for obs in ("instant", "delayed"):
                ov = {"network.observer_messages": obs} if name != "mixed-fleet" else {}
                if name == "mixed-fleet" and obs == "delayed":
                    continue
                tasks.append((("beyond", name, p, obs), task_run, (name, p, ov)))
    if "gust" in vset.scenarios:  # the gust as a wind on the ideal model (an aircraft's gust)
        tasks.append((("run", "gust-wind", "ideal"), task_run, ("gust-wind", "ideal", {})))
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


class _CacheStore:
    """The result cache as the runner's store: a task is put in it when it is collected."""

    def __init__(self, cache: ResultCache) -> None:
        self.cache = cache

    def get(self, key: str) -> tuple[bool, Any]:
        """Cached tasks are never submitted (:func:`run_tasks` reads them first)."""
        return False, None

    def put(self, task) -> None:
        """Keep a finished task's result (its value is ``(result, seconds)``)."""
        if task.error is None:
            with deferred_interrupts():
                self.cache.put(task.key, task.value[0])

    def flush(self) -> None:
        """Each result is written when it is put."""


def run_tasks(
    tasks: list[tuple],
    workers: int,
    cache: ResultCache | None = None,
    searches=None,
    scheduler: str | None = None,
    seconds: dict[str, float] | None = None,
) -> dict:
    """Run tasks on the runner's pool, with progress and ETA on stderr.

    ``seconds``, if given, gets each kind of task's (``key[0]``) time in its worker added to it.

    The pool is ``workers`` local processes, or the cluster of a Dask ``scheduler``.

    A task whose result the ``cache`` holds (same function, arguments and fingerprint) is
    not run again; every other one is put in it as soon as it finishes, an interrupted run's
    too (the runner keeps what has finished before it ends its workers). ``searches``
    (:class:`~validation.studies.margins.SearchSet`) advance on the same pool meanwhile:
    their points go out first, as their rounds are the longest chains, and at most one task
    per worker waits beside them, so that a round never queues behind the whole set.
    """
    cache = cache or ResultCache(None)
    results: dict = {}
    todo = []
    twins: dict[str, list] = {}  # a task's cache key -> the later keys that ask the same task
    for key, fn, args in tasks:
        at = cache.key(fn.__name__, args)
        got = cache.get(at)
        if got is not None:
            results[key] = got
        elif at in twins:
            twins[at].append(key)
        else:
            twins[at] = []
            todo.append((key, fn, args))
    if results:
        progress.info(f"{len(results)} of {len(tasks)} tasks reused from the cache")
    pending = iter(enumerate(todo))
    inflight: set = set()
    with runner(workers, scheduler, _CacheStore(cache)) as pool, Progress(len(todo), "task") as bar:
        if searches is not None:
            searches.feed(pool)
        while True:
            while len(inflight) < max(1, pool.capacity):
                nxt = next(pending, None)
                if nxt is None:
                    break
                index, (_, fn, args) = nxt
                task = pool.submit(_run_task, fn, args, key=cache.key(fn.__name__, args))
                task.index = index
                inflight.add(task)
            margin = list(searches.running) if searches is not None else []
            if not inflight and not margin:
                break
            for task in pool.wait_any([*inflight, *margin]):
                if task not in inflight:
                    searches.collect(task)
                    continue
                inflight.discard(task)
                key = todo[task.index][0]
                results[key], took = task.result()
                for twin in twins[task.key]:
                    results[twin] = results[key]
                if seconds is not None:
                    seconds[key[0]] = seconds.get(key[0], 0.0) + took
                bar.step(f"{' '.join(str(k) for k in key)} ({took:.1f} s)")
            if searches is not None:
                searches.feed(pool)
    return results


def scenario_hash(name: str) -> str:
    """Short hash of a scenario's resolved parameters (printed on every page)."""
    return hashlib.sha256(repr(load_scenario(name)).encode()).hexdigest()[:12]


def margin_searches(vset: ValidationSet, exact_s: float, cache: ResultCache | None = None):
    """Every axis on every plant, and the validity maps (``wingman margins``), not started.

    A :class:`~validation.studies.margins.SearchSet` for :func:`run_tasks`' pool; read its
    rows with :func:`margin_rows`.
    """
    from wingman.validation.studies.margins import Job, SearchSet, applies, parse_axes

    s = load_scenario(vset.margin_scenario)
    plants = ["ideal", *vset.aircraft]
    axes = parse_axes(list(vset.margin_axes), s, exact_s)
    jobs = [Job(a, p) for a in axes for p in plants if applies(a, p)]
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
    return SearchSet(vset.margin_scenario, s, jobs, vset.margin_seeds, cache=cache)


def margin_rows(searches) -> dict[str, Any]:
    """The rows of finished :func:`margin_searches`: the margins, the validity maps, the runs."""
    rows = searches.rows()
    return {
        "rows": [r for r in rows if "at" not in r],
        "maps": [r for r in rows if "at" in r],
        "flown": dict(searches.flown),
        "seconds": dict(searches.seconds),
    }


def work_counts(tasks: list[tuple], margins: dict[str, Any]) -> dict[str, int]:
    """What a validate flew: its tasks and its margin searches' runs by plant.

    ``tasks_distinct`` counts the tasks but once each that asks the same run as another
    (:func:`run_tasks` flies it once).
    ``margin_runs_jsbsim`` counts the JSBSim runs the searches flew, ``margin_runs_locator``
    the point-mass runs that located the guided ones (:class:`~validation.studies.margins.
    Guided`), ``margin_runs_cheap`` the runs of the searches on the ideal model and the
    point mass themselves, all flown by this run (not those read from the cache);
    ``margin_verdicts`` the verdicts the rows read, more than the runs where a run served
    several points (no gust, on every gust axis) or came from the cache.
    """
    rows = margins["rows"] + margins["maps"]
    flown = margins.get("flown", {})
    return {
        "tasks": len(tasks),
        "tasks_distinct": len({ResultCache(None).key(fn.__name__, args) for _, fn, args in tasks}),
        "margin_searches": len(rows),
        "margin_runs_jsbsim": flown.get("jsbsim", 0),
        "margin_runs_locator": flown.get("locator", 0),
        "margin_runs_cheap": flown.get("cheap", 0),
        "margin_verdicts": sum(r["runs"] + (r.get("locator") or {}).get("runs", 0) for r in rows),
    }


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


FIT_WINDOW_S = (60.0, 120.0)  # the late window of the per-follower fits (one mode left)


def follower_rates(results: dict, vset: ValidationSet, theory: dict) -> list[dict[str, Any]]:
    """Each follower's late decay on ``paper`` against the root of the mode its error carries.

    The ideal model flies ``paper`` to 120 s here (cheap) and each follower's largest error
    component is fitted by a damped cosine over :data:`FIT_WINDOW_S`; an aircraft's run is
    fitted from 60 s until its error falls to 3x its residual floor (no fit if that leaves
    less than 15 s). The prediction is the rightmost root of the slowest mode the follower
    carries (:func:`wingman.controllers.modes.follower_roots`), on the double integrator and,
    for an aircraft, with its identified first-order lag.
    """
    from wingman.controllers.modes import fit_damped_cosine, follower_roots
    from wingman.controllers.stability import ClosedLoop

    base = load_scenario("paper")
    loop = closed_loop(base)
    ideal_roots = follower_roots(loop, base.delay.tau_s)
    offsets = base.offsets()[:, :3]
    rows = []
    for p in ("ideal", *vset.aircraft):
        if p == "ideal":
            s = load_scenario("paper", {"simulation.horizon_s": 120.0, "criterion.cap_s": 120.0})
            series = metrics.figure_series(simulate(s)[0], s.simulation.rate_hz)
            roots = ideal_roots
        else:
            res = results.get(("run", "paper", p))
            if res is None or res["summary"]["status"] == "failed":
                continue
            series = res["series"]
            lagged = ClosedLoop(loop.pi, loop.position_gain, loop.velocity_gain, theory[p]["lag_s"])
            roots = follower_roots(lagged, base.delay.tau_s)
        t = series["t_s"]
        sigma = series["p_m"] - series["p0_m"][:, None, :] - offsets
        floor = (
            ((res["summary"].get("criterion") or {}).get("residual_max_m") or 0.0)
            if p != "ideal"
            else 0.0
        )
        for r, ri in zip(roots, ideal_roots, strict=True):
            i = r["follower"]
            err = np.abs(sigma[:, i]).max(axis=1)
            stop = FIT_WINDOW_S[1]
            if floor > 0:
                low = np.flatnonzero((t >= FIT_WINDOW_S[0]) & (err < 3 * floor))
                stop = float(t[low[0]]) if low.size else float(t[-1])
            w = (t >= FIT_WINDOW_S[0]) & (t <= stop)
            fit = None
            if stop - FIT_WINDOW_S[0] >= 15.0:
                comp = int(np.argmax(np.abs(sigma[w, i]).max(axis=0)))
                fit = fit_damped_cosine(t[w], sigma[w, i, comp], r["root"])
            rows.append(
                {
                    "quantity": f"UAV{i + 1} late decay rate (1/s), mode of UAV{r['mode'] + 1}",
                    "scenario": "paper",
                    "plant": p,
                    "predicted": r["root"].real,
                    "predicted_ideal": ri["root"].real,
                    "predicted_rad_s": abs(r["root"].imag),
                    "measured": None if fit is None else fit[0],
                    "measured_rad_s": None if fit is None else fit[1],
                    "window_s": [FIT_WINDOW_S[0], stop],
                }
            )
    return rows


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
    rows += follower_rates(results, vset, theory)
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
                "quantity": "gust peak error (m), predicted by the double integrator with the "
                "airframe's first-order lag",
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

    def ens(variant: str, p: str) -> dict[str, list] | None:
        got = {d: results.get(("ensemble", variant, p, d)) for d in START_SPREAD_M}
        return None if None in got.values() else {d: r["rows"] for d, r in got.items()}

    def seeded(name: str, p: str) -> list | None:
        return seed_rows(results, name, p)

    def margin_rows(axis: str, p: str) -> list[dict]:
        return [r for r in margins["rows"] if r["axis"] == axis and (r["aircraft"] or "ideal") == p]

    def arrival(p: str) -> str:
        """When the gust arrives against the join of the same plant's paper run."""
        crit = (run("paper", p) or {}).get("criterion") or {}
        t = crit.get("within_tolerance_from_s")
        start = load_scenario("gust").gust.start_s
        return (
            f"the gust starts at {start:g} s, the join is within the tolerance from {t:.0f} s"
            if t is not None
            else f"the gust starts at {start:g} s"
        )

    def span(p: str) -> float:
        return load_scenario("paper").safety.span_m if p == "ideal" else load_aircraft(p).span_m

    rows = [
        (
            "convergence",
            "The formation converges (Figs 8-10)",
            lambda p, k: audit.convergence(run("paper", p), ideal_twin("paper", p), join(p), k),
        ),
        (
            "coupling",
            "Coupling accelerates convergence (Figs 12-13, Table 4), against the paper's own "
            "control (a = 0, the same K)",
            lambda p, k: audit.coupling(ens("coupled", p), ens("traditional", p), "the paper's"),
        ),
        (
            "coupling_matched",
            "Coupling accelerates convergence, against the gain-matched baseline (a = 0, "
            "K_i raised to the same modes of Pi)",
            lambda p, k: audit.coupling(ens("coupled", p), ens("matched", p), "gain-matched"),
        ),
        (
            "delay_aware",
            "Delay-aware law holds the formation at tau = 0.2 s; delay-unaware fails (Fig. 14)",
            lambda p, k: audit.delay_aware(run("paper", p), run("delay-unaware", p), k),
        ),
        (
            "gust",
            "Smooth convergence under the 1-cosine gust as the paper writes it: a disturbance "
            "on the velocity states (Figs 16-17)",
            lambda p, k: audit.gust(run("gust", p) if p == "ideal" else None, [], k),
        ),
        (
            "gust_wind",
            "The same gust as a wind, arriving at 5 s, during the join",
            lambda p, k: audit.gust(
                run("gust-wind" if p == "ideal" else "gust", p),
                margin_rows("gust", p),
                k,
                arrival(p),
            ),
        ),
        (
            "gust_formed",
            "The same gust as a wind on a formation already formed up",
            lambda p, k: audit.gust(run("gust-formed", p), [], k),
        ),
        (
            "random_delay",
            "Smooth convergence under random delay 0.15-0.25 s (Figs 18-19)",
            lambda p, k: audit.seeded(seeded("random-delay", p), span(p), k),
        ),
        (
            "turbulence",
            "Beyond the paper: the formation held in MIL-spec turbulence (scenario turbulence)",
            lambda p, k: audit.seeded(seeded("turbulence", p), span(p), k),
        ),
        (
            "delay_margin",
            "The guarantee holds up to the certified delay (Eq. 25)",
            lambda p, k: audit.delay_margin(
                next(iter(margin_rows("stability", p)), None),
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
            "cells": {p: cell(p, 1.0) for p in plants},
            "by_tolerance": {
                f"{k:g}": {p: {x: cell(p, k)[x] for x in ("verdict", "class")} for p in plants}
                for k in TOLERANCE_FACTORS
            }
            if claim in audit.TOLERANCE_CLAIMS
            else None,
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
                "Smooth convergence under the 1-cosine gust (Figs 16-17; the ideal model on "
                "its velocity states, an aircraft through it as a wind)",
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


def theory_table(stability: dict, observer: dict | None = None) -> list[dict[str, Any]]:
    """The plant-independent claims, once: the observer, the certificates and bounds.

    The observer (Eq. 5-7) estimates the leader from the leader's state and the neighbours'
    estimates, never from a follower's own motion: its convergence is the same on every plant.
    """
    s = stability
    obs = []
    if observer is not None:
        cell = audit.observer(observer)
        t = observer.get("observer_convergence_s")
        obs = [
            {
                "claim": "Observer converges within 3 s (Fig. 11), the same on every plant",
                "value_s": t,
                "verdict": cell["verdict"],
            }
        ]
    return [
        *obs,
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
            "claim": "Eq. 26-27 admits tau = 0.2 s with the most strict certificate's Q, R",
            "value_s": s["norm_bound_max_tau_s"],
            "verdict": "holds" if s["norm_bound_max_tau_s"] >= 0.2 else "fails",
        },
        *(
            [
                {
                    "claim": "Eq. 26-27 over every certificate feasible at tau = 0.2 s: the "
                    f"smallest bound ({rng['min_s']:.3g} s) and the largest; a sufficient "
                    "condition must stay below the exact margin "
                    f"({s['exact_delay_margin_s']:.4g} s)",
                    "value_s": rng["max_s"],
                    "verdict": "holds"
                    if rng["max_s"] <= s["exact_delay_margin_s"]
                    else "fails: not a stability test",
                }
            ]
            if (rng := s.get("norm_bound_range_s")) and rng["max_s"] is not None
            else []
        ),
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
            row = audit.ladder_row(rungs, names, rungs.pop("lag_alone", None))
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
    figures: tuple[str, ...] = ("svg",),
    series: bool = False,
    cache_dir: Path | None = None,
    fresh: bool = False,
    scheduler: str | None = None,
) -> dict[str, Any]:
    """Run the validation set and write ``summary.json`` and the HTML report under ``out``.

    ``laws`` are flown beside the paper's (on the ideal model and the first aircraft), with
    their rows in the claims audit and Table 4. ``figures`` are the formats written besides
    the SVG the pages show (``("svg", "pdf")``); ``series`` writes the run data behind every
    figure (``data/*.npz``). Every finished task and margin run is kept in ``cache_dir``
    (default: ``.wingman-cache`` beside ``out``) under the hash of its inputs and reused by
    the next run unless ``fresh`` (an interrupted run's too: the same command goes on from
    there); ``summary.json`` counts what was reused. With a Dask ``scheduler`` the tasks and
    margin runs go to its cluster (the pages are drawn on ``workers`` local processes).
    """
    folder = out if isinstance(out, OutputFolder) else OutputFolder(out)
    out = folder.root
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
    progress.info("stability of the paper scenario")
    stability = stability_result(load_scenario("paper"), simulate_checks=not quick)
    theory = lag_theory(vset.aircraft)
    workers = workers or os.cpu_count() or 1
    cache = ResultCache(cache_dir or out.parent / ".wingman-cache", fresh)
    exact_s = stability["exact_delay_margin_s"]
    searches = margin_searches(vset, exact_s, cache) if vset.margin_axes else None
    timing = {"setup_s": time.perf_counter() - started}
    progress.info("the tasks, and the margins of every axis and plant beside them")
    # each finished one is in the cache
    task_s: dict[str, float] = {}
    results = run_tasks(tasks, workers, cache, searches, scheduler, task_s)
    timing["tasks_and_margins_s"] = time.perf_counter() - started - timing["setup_s"]
    margins = margin_rows(searches) if searches is not None else {"rows": [], "maps": []}
    # the time each kind of work took in the workers (what 2 cores divide), this run's only
    work_s = {
        "tasks": {k: round(v, 1) for k, v in sorted(task_s.items())},
        "margin_runs": {k: round(v, 1) for k, v in sorted(margins.get("seconds", {}).items())},
    }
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
        "environment": environment([load_aircraft(ac).model for ac in vset.aircraft]),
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
        "model_notes": {ac: note for ac in vset.aircraft if (note := load_aircraft(ac).model_note)},
        "scan_points": SCAN_POINTS,
        "margin_seeds": vset.margin_seeds,
        "small_errors": SMALL_ERRORS,
        "theory": theory_table(
            stability, (results.get(("run", "observer-zero", "ideal")) or {}).get("summary")
        ),
        "legend": audit.LEGEND,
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
            "figures": delay_figures(
                margins["rows"],
                stability,
                theory,
                {k[1]: v for k, v in results.items() if k[0] == "channels"},
            ),
        },
        "channels": {k[1]: v for k, v in results.items() if k[0] == "channels"},
        "margins": margins["rows"],
        "margins_scenario": vset.margin_scenario,
        "validity_maps": margins["maps"],
        "gap_decomposition": ladder_rows(results, vset),
        "ladder_labels": LADDER_LABELS,
        "predicted_vs_measured": predictions(results, vset, theory),
        "bandwidth_sweep": [results[k] for k in sorted(results, key=str) if k[0] == "bandwidth"],
        "string_stability": {
            "margin": string_margin("scale") if vset.string_delays else None,
            "chain": [results[k] for k in sorted(results, key=str) if k[0] == "string"],
        },
        "beyond_the_paper": beyond_rows(results, vset, margins["rows"]),
        "manoeuvres": manoeuvre_rows(results, vset, margins["rows"]),
        "stability": stability,
        "runs": {
            "/".join(str(k) for k in key): res["summary"]
            for key, res in results.items()
            if key[0] in ("run", "sweep", "beyond")
        },
        "elapsed_s": time.perf_counter() - started,
        "timing_s": timing,
        "work": work_counts(tasks, margins),
        "work_s": work_s,
        "cache": cache.counts(),
    }
    summary = strict(summary)
    folder.write_text("summary.json", dumps(summary, indent=2))
    if series:
        save_series(folder, results)
    with owned_pool(workers) as pool:
        build_report(out, summary, results, vset, pool, figures)
    return summary


def delay_figures(
    rows: list[dict], stability: dict, theory: dict, channels: dict | None = None
) -> dict[str, dict]:
    """The three delay figures per plant, never merged into one number.

    ``boundary``: the stability boundary (the delay at which small errors start to grow) with
    its bracket, beside the theory a linear model predicts (the sampled exact margin of the
    double integrator on the ideal model, the exact margin with the airframe's identified lag
    on an aircraft, and with its identified channels, ``channel_theory_s``, at each step
    size); ``limit_cycle``: the residual and stability class at each delay flown by
    the precision search (where a loop past its boundary settles, saturation bounding it);
    ``precision``: the largest delay held at 0.25-4x the tolerance.
    """
    out: dict[str, dict] = {}
    for r in rows:
        p = r["aircraft"] or "ideal"
        fig = out.setdefault(p, {})
        if r["axis"] == "stability":
            fig["boundary"] = {k: r.get(k) for k in ("critical", "held_up_to", "bracket")}
            fig["boundary"]["held_set_text"] = r.get("held_set_text")
            ends = r.get("bracket") or []
            fig["boundary"]["saturation"] = max(
                (q["late_saturation_fraction"] or 0.0 for q in r["points"] if q["value"] in ends),
                default=None,
            )
            fig["theory_s"] = (
                stability["discrete_delay_margin_s"]
                if p == "ideal"
                else theory.get(p, {}).get("exact_s")
            )
            ident = (channels or {}).get(p)
            if ident:  # the identified channels' prediction, at each step size
                fig["channel_theory_s"] = {k: m["margin_s"] for k, m in ident["margins"].items()}
                fig["channel_theory_binding"] = {
                    k: f"{m['channel']}, mode {m['mode']:g}" for k, m in ident["margins"].items()
                }
        elif r["axis"] == "delay":
            fig["limit_cycle"] = [
                {k: q[k] for k in ("value", "residual_max_m", "verdicts", "failure")}
                for q in r["points"]
            ]
            fig["precision"] = r.get("by_tolerance")
    return out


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
    error; the turn's row carries the plant's steady turn error per deg/s (a gain).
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
                        "residual_max_m": crit.get("residual_max_m"),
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
