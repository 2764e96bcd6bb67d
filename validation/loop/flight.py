"""Fly a scenario on JSBSim aircraft with the ideal model alongside (``wingman fly``).

Both runs use the same scenario, adapted to the aircraft: the leader's speed becomes the
aircraft's trim speed (its direction is the scenario's), so both plants fly the same reference
on the same grid with the same delays and gust. The JSBSim plant differs only in the plant.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from wingman.aircraft.config import AircraftConfig
from wingman.aircraft.earth import G0_MPS2
from wingman.aircraft.plant import GustSetup, JSBSimPlant, TurbulenceSetup
from wingman.validation.loop import metrics
from wingman.validation.loop.parts import PlantParts
from wingman.validation.loop.plants import LimitedIdealPlant
from wingman.validation.loop.scenario import (
    Scenario,
    ScenarioError,
    load_aircraft,
    require_jsbsim_model,
)
from wingman.validation.loop.simulate import Run, simulate, simulate_batch
from wingman.validation.output import safe_name

from wingman.folders import OutputFolder

FDM_RATE_HZ = 120
FDM_DT_S = 1.0 / FDM_RATE_HZ


def fleet(scenario: Scenario, config: AircraftConfig) -> list[AircraftConfig]:
    """The airframe of every UAV, the leader first: ``formation.aircraft``, or ``config`` for all.

    Raises
    ------
    ScenarioError
        If a follower's speed band does not hold the leader's trim speed (it could not keep
        station with the leader), naming the airframe.
    """
    names = scenario.formation.aircraft
    configs = (
        [load_aircraft(name) for name in names] if names else [config] * (scenario.n_followers + 1)
    )
    speed = configs[0].trim.speed_mps
    for i, c in enumerate(configs[1:], 1):
        lim = c.limits
        if not lim.speed_min_mps <= speed <= lim.speed_max_mps:
            raise ScenarioError(
                f"{scenario.name}: formation.aircraft: UAV{i} ({c.name}) cannot fly the "
                f"leader's ({configs[0].name}) {speed:g} m/s: its speed band is "
                f"{lim.speed_min_mps:g}-{lim.speed_max_mps:g} m/s"
            )
    return configs


def check_flyable(scenario: Scenario, config: AircraftConfig, plant: str = "jsbsim") -> None:
    """Refuse, before any run, what an aircraft plant cannot fly (exit 2 at the door).

    JSBSim: the control period must be a whole number of JSBSim steps, the model must exist,
    and a mixed fleet's followers must be able to fly the leader's speed. The point mass: its
    ``[pointmass]`` table must be identified, and it flies one airframe.
    """
    if plant not in PLANTS:
        raise ScenarioError(f"unknown plant {plant!r} (one of {', '.join(PLANTS)})")
    for c in fleet(scenario, config):
        if not c.stall.identified:
            raise ScenarioError(
                f"{c.name}: its [stall] table is not identified: run wingman identify "
                f"{c.name} --write"
            )
    check_manoeuvres(scenario, config)
    check_wind(scenario, config)
    if plant == "pointmass":
        if not config.pointmass.identified:
            raise ScenarioError(
                f"{config.name}: its [pointmass] table is not identified: run "
                f"wingman identify {config.name} --write"
            )
        if scenario.formation.aircraft:
            raise ScenarioError(
                f"{scenario.name}: formation.aircraft: the point mass flies one airframe "
                "(mixed fleets fly on JSBSim)"
            )
        return
    rate = scenario.simulation.rate_hz
    if FDM_RATE_HZ % rate:
        ok = [r for r in range(1, FDM_RATE_HZ + 1) if FDM_RATE_HZ % r == 0]
        raise ScenarioError(
            f"{scenario.name}: simulation.rate_hz = {rate} Hz does not divide the JSBSim rate "
            f"of {FDM_RATE_HZ} Hz (use one of {', '.join(map(str, ok))})"
        )
    for c in fleet(scenario, config):
        require_jsbsim_model(c)


def check_manoeuvres(scenario: Scenario, config: AircraftConfig) -> None:
    """Refuse a leader manoeuvre that an airframe of the formation cannot fly at trim speed.

    Every UAV flies the leader's path (the offsets are fixed in ENU, Eq. 8): a turn needs the
    bank ``atan(V omega / g)`` within ``bank_max_deg``; a climb or descent the path angle
    within ``climb_max_deg`` / ``dive_max_deg`` and the rate within the sustained one,
    ``V a_t / g`` with the along-track authority; the speed changes keep ``V`` inside the
    protection speed band.
    """
    g = G0_MPS2
    configs = fleet(scenario, config)
    for i, m in enumerate(scenario.leader.manoeuvres):
        key = f"{scenario.name}: leader.manoeuvres[{i}]"
        for c in configs:
            lim, auth = c.limits, c.authority
            speed = configs[0].trim.speed_mps + sum(
                p.speed_change_mps for p in scenario.leader.manoeuvres[: i + 1]
            )
            if m.kind == "turn":
                bank = math.degrees(math.atan(speed * math.radians(abs(m.value())) / g))
                if bank > lim.bank_max_deg:
                    raise ScenarioError(
                        f"{key}: a {m.value():g} deg/s turn at {speed:g} m/s needs {bank:.1f} deg "
                        f"of bank, beyond the {c.name}'s bank_max_deg = {lim.bank_max_deg:g}"
                    )
            elif m.kind == "climb":
                up = m.value() > 0
                angle = math.degrees(math.atan2(abs(m.value()), speed))
                limit = lim.climb_max_deg if up else lim.dive_max_deg
                rate = speed * abs(auth.along_track_max_mps2 if up else auth.along_track_min_mps2)
                if angle > limit or abs(m.value()) > rate / g:
                    raise ScenarioError(
                        f"{key}: a {m.value():g} m/s {'climb' if up else 'descent'} at {speed:g} "
                        f"m/s is beyond the {c.name}'s ({limit:g} deg, {rate / g:.2f} m/s "
                        "sustained)"
                    )
            elif not lim.speed_min_mps <= speed <= lim.speed_max_mps:
                raise ScenarioError(
                    f"{key}: the speed change takes the formation to {speed:g} m/s, outside the "
                    f"{c.name}'s speed band [{lim.speed_min_mps:g}, {lim.speed_max_mps:g}] m/s"
                )


def check_wind(scenario: Scenario, config: AircraftConfig) -> None:
    """Refuse a steady wind that takes the leader outside an airframe's protection speed band.

    On the ``ground`` reference the leader holds its ground velocity (the trim speed over the
    ground), so its airspeed is ``|v - w|``; on ``air`` it holds the trim airspeed.
    """
    if scenario.wind.steady().calm or scenario.leader.reference == "air":
        return
    adapted = adapt_to_aircraft(scenario, config)
    x0 = adapted.leader_initial()
    airspeed = float(np.linalg.norm(x0[3:] - scenario.wind.steady().at(x0[2])))
    for c in fleet(scenario, config):
        lim = c.limits
        if not lim.speed_min_mps <= airspeed <= lim.speed_max_mps:
            raise ScenarioError(
                f"{scenario.name}: [wind]: the leader holding {math.hypot(*x0[3:]):g} m/s over "
                f"the ground flies {airspeed:.1f} m/s through the air, outside the {c.name}'s "
                f"speed band {lim.speed_min_mps:g}-{lim.speed_max_mps:g} m/s (true airspeed; "
                f'leader.reference = "air" holds the airspeed instead)'
            )


def adapt_to_aircraft(scenario: Scenario, config: AircraftConfig) -> Scenario:
    """The scenario with the leader flying at its aircraft's trim speed (same direction).

    The leader's aircraft is ``config``, or the first of ``formation.aircraft``.
    """
    if scenario.formation.aircraft:
        config = fleet(scenario, config)[0]
    v = np.array(scenario.leader.velocity_mps, float)
    speed = float(np.linalg.norm(v))
    direction = v / speed if speed > 0 else np.array([1.0, 0.0, 0.0])
    leader = dataclasses.replace(
        scenario.leader, velocity_mps=tuple(float(c) for c in config.trim.speed_mps * direction)
    )
    return dataclasses.replace(scenario, leader=leader)


PLANTS = ("jsbsim", "pointmass")


def parse_plant(text: str) -> tuple[str, str | None]:
    """A plant as batches name it: ``ideal``, ``NAME`` or ``jsbsim:NAME``, ``pointmass:NAME``.

    Returns ``(kind, aircraft)``; the aircraft is loaded (and so checked) by the caller.

    Raises
    ------
    ScenarioError
        On an unknown kind.
    """
    if text == "ideal":
        return "ideal", None
    kind, sep, name = text.partition(":")
    if not sep:
        return "jsbsim", text
    if kind not in PLANTS or not name:
        raise ScenarioError(
            f"unknown plant {text!r}: ideal, an aircraft (JSBSim), jsbsim:NAME or pointmass:NAME"
        )
    return kind, name


def plant_key(kind: str, aircraft: str | None) -> str:
    """The inverse of :func:`parse_plant`: ``ideal``, ``NAME`` (JSBSim) or ``pointmass:NAME``."""
    if kind == "ideal":
        return "ideal"
    return aircraft if kind == "jsbsim" else f"{kind}:{aircraft}"


def disturbances(parts: PlantParts) -> tuple[GustSetup | None, TurbulenceSetup | None]:
    """The runs' gust and turbulence as the aircraft plants take them.

    With per-run gusts (``parts.per_run``: a batch of search points) the setup's vector is a
    unit one and the plant takes each run's peak from ``parts.gust_peaks_mps``.
    """
    g, t = parts.gust, parts.turbulence
    gust = None
    if np.any(parts.gust_peaks_mps):
        vec = (1.0, 0.0, 0.0) if parts.per_run else tuple(float(c) for c in parts.gust_peaks_mps[0])
        gust = GustSetup(vec, g.start_s, g.duration_s, g.apply_to_leader, g.front_speed_mps)
    turb = None if t.kind == "none" else TurbulenceSetup(t.kind, t.severity, t.wind_20ft_mps)
    return gust, turb


def pointmass_factory(config: AircraftConfig, log: bool = True):
    """Plant factory flying ``config``'s Appendix A point mass (batched; ``log`` keeps extras).

    A batch of search points (``PlantParts.per_run``) flies each run's own initial positions
    and gust peak.
    """
    from wingman.aircraft.pointmass import PointMassPlant

    def factory(p: PlantParts) -> PointMassPlant:
        gust, turb = disturbances(p)
        return PointMassPlant(
            config,
            p.leader_x,
            p.followers_x,
            p.dt_s,
            p.n_runs,
            gust,
            turb,
            seed=p.seed,
            log=log,
            reference=p.reference,
            wind=p.wind,
            mass_factor=p.mass_factor,
            gust_peaks_mps=p.gust_peaks_mps if p.per_run else None,
        )

    return factory


def fly_batch(runs: Sequence[Scenario], config: AircraftConfig) -> list[Run]:
    """The points of a search flown on the point mass in one batch, each as :func:`fly_alone`."""
    adapted = []
    for s in runs:
        check_flyable(s, config, "pointmass")
        adapted.append(adapt_to_aircraft(s, config))
    return simulate_batch(adapted, pointmass_factory(config))


def fly_runs(runs: Sequence[Scenario], plant: str, logs: bool = True) -> list[Run]:
    """Runs that differ only in what a batch's runs may, each as alone on ``plant``.

    ``plant``: ``ideal``, ``NAME`` or ``pointmass:NAME``; one batch where the plant steps runs
    as one array (the ideal model, the point mass; :mod:`validation.loop.batch`), else one by
    one (JSBSim; ``logs=False`` keeps only the clipped flags, see :func:`fly_alone`).
    """
    kind, aircraft = parse_plant(plant)
    if kind == "ideal":
        return simulate_batch(runs)
    config = load_aircraft(aircraft)
    if kind == "pointmass":
        return fly_batch(runs, config)
    return [fly_alone(s, config, kind, logs) for s in runs]


def plant_factory(
    scenario: Scenario, config: AircraftConfig, plant: str = "jsbsim", logs: bool = True
):
    """The factory of an aircraft plant: ``jsbsim`` (6-DoF) or ``pointmass`` (Appendix A).

    ``logs=False``: a JSBSim plant keeps only the clipped flags (:class:`JSBSimPlant`).
    """
    if plant == "pointmass":
        return pointmass_factory(config)
    return jsbsim_factory(scenario, config, logs=logs)


def fly_alone(
    scenario: Scenario, config: AircraftConfig, plant: str = "jsbsim", logs: bool = True
) -> Run:
    """The scenario adapted to the aircraft, flown on one aircraft plant only (no ideal twin).

    ``logs=False``: on JSBSim, ``extras`` holds only ``clipped`` (what a verdict reads).
    """
    check_flyable(scenario, config, plant)
    adapted = adapt_to_aircraft(scenario, config)
    return simulate(adapted, plant_factory(adapted, config, plant, logs))[0]


def jsbsim_factory(
    scenario: Scenario, config: AircraftConfig, inner_loops: str = "system", logs: bool = True
):
    """Plant factory for :func:`validation.loop.simulate.simulate` flying ``config`` on JSBSim.

    ``inner_loops`` chooses the JSBSim system (default) or the reference Python loops;
    ``logs=False`` keeps only the clipped flags of the per-step logs (:class:`JSBSimPlant`).
    """
    configs = fleet(scenario, config)

    def factory(p: PlantParts) -> JSBSimPlant:
        if p.n_runs != 1:
            raise ValueError("the JSBSim plant flies one run at a time")
        seq = np.random.SeedSequence(p.seed).spawn(p.n_followers + 2)[1:]
        gust, turb = disturbances(p)
        return JSBSimPlant(
            configs,
            p.leader_x,
            p.followers_x[0],
            p.dt_s,
            FDM_DT_S,
            [int(s.generate_state(1)[0] % (2**31 - 1)) for s in seq],
            gust,
            turb,
            inner_loops,
            p.reference,
            p.wind,
            p.mass_factor,
            logs,
        )

    return factory


def _run_summary(run: Run, scenario: Scenario, span_m: float | None = None) -> dict[str, Any]:
    m = metrics.summary(run, scenario.metrics.settling_fraction, scenario.metrics.observer_fraction)
    return {
        "metrics_span_s": [0.0, float(min(run.horizon_s, run.t_s[-1]))] if len(run.t_s) else None,
        "iae": m["iae"],
        "itae": m["itae"],
        "final_error_m": m["final_error_m"],
        "settling_time_s": m["settling_time_s"],
        "max_error_m": m["max_error_m"],
        "duration_s": float(run.t_s[-1]) if len(run.t_s) else 0.0,
        "criterion": m.get("criterion"),
        "safety": metrics.safety(run, scenario.build_topology().hops(), scenario.safety, span_m),
    }


def fidelity(jsb: Run, ideal: Run) -> dict[str, float]:
    """How far the JSBSim (or point-mass) run is from the ideal one, over the horizon.

    ``accel_tracking_rms_mps2``: RMS over followers and time of achieved minus commanded
    acceleration (the achieved value one control period after the command), split into
    ``clipping_rms_mps2`` (command minus clipped command: what the envelope protection took
    off, every sample) and ``inner_loop_tracking_rms_mps2`` (achieved minus command over the
    samples the protection left alone, where the clipped command is the command: what the
    inner loops did not follow); ``max_deviation_m``: max over time and followers of
    ``|p_jsbsim - p_ideal|``; ``saturation_fraction``: share of follower samples whose command
    the envelope clipped.
    """
    horizon = int(np.searchsorted(jsb.t_s, jsb.horizon_s + 1e-9, side="right"))
    ex = {k: v[:horizon] for k, v in jsb.extras.items() if isinstance(v, np.ndarray)}
    u, ach = ex["u_mps2"][:, 1:], ex["achieved_mps2"][:, 1:]
    err2 = np.sum((ach[1:] - u[:-1]) ** 2, axis=-1)
    free = ~ex["clipped"][:-1, 1:]
    k = min(len(jsb.t_s), len(ideal.t_s), horizon)
    dev = np.linalg.norm(jsb.x[:k, :, :3] - ideal.x[:k, :, :3], axis=-1)
    return {
        "accel_tracking_rms_mps2": float(np.sqrt(np.mean(err2))),
        "clipping_rms_mps2": float(np.sqrt(np.mean(ex["clip_mps2"][:, 1:] ** 2))),
        "inner_loop_tracking_rms_mps2": float(np.sqrt(np.mean(err2[free]))) if free.any() else None,
        "max_deviation_m": float(dev.max()),
        "saturation_fraction": float(np.mean(ex["clipped"][:, 1:])),
    }


def gap_runs(adapted: Scenario, config: AircraftConfig) -> dict[str, Run]:
    """The ideal model with the airframe's acceleration limits, and with limits + lag.

    With the ideal and JSBSim runs these split the gap between ideal and JSBSim into
    saturation, inner-loop lag and the rest of the 6-DoF dynamics.
    """
    auth, lag = config.authority, config.gains.lag_s
    return {
        "ideal_limited": simulate(adapted, lambda p: LimitedIdealPlant(p, auth, 0.0))[0],
        "ideal_limited_lag": simulate(adapted, lambda p: LimitedIdealPlant(p, auth, lag))[0],
    }


def fly(
    scenario: Scenario, config: AircraftConfig, inner_loops: str = "system", plant: str = "jsbsim"
) -> tuple[Run, Run]:
    """Fly the scenario on an aircraft plant and on the ideal model: ``(plant_run, ideal_run)``.

    ``plant``: ``jsbsim`` (default) or ``pointmass`` (the airframe's Appendix A twin);
    ``inner_loops`` (JSBSim): ``system`` (in JSBSim, the default) or ``python`` (reference).
    """
    check_flyable(scenario, config, plant)
    adapted = adapt_to_aircraft(scenario, config)
    if plant == "pointmass":
        factory = pointmass_factory(config)
    else:
        factory = jsbsim_factory(adapted, config, inner_loops)
    flown = simulate(adapted, factory)[0]
    ideal = simulate(adapted)[0]
    return flown, ideal


def fly_result(
    scenario: Scenario, config: AircraftConfig, save: Path | None = None, plant: str = "jsbsim"
) -> dict:
    """``wingman fly`` as a JSON-ready dict (and the time series under ``save`` if given)."""
    adapted = adapt_to_aircraft(scenario, config)
    jsb, ideal = fly(scenario, config, plant=plant)
    if save is not None:
        save_runs(save, {plant: jsb, "ideal": ideal})
    return {
        "scenario": scenario.name,
        "plant": plant,
        "aircraft": "+".join(c.name for c in fleet(scenario, config))
        if scenario.formation.aircraft
        else config.name,
        "status": "failed" if jsb.failure else "ok",
        "failure": jsb.failure,
        "leader_speed_mps": math.hypot(*adapted.leader.velocity_mps),
        "tau_s": scenario.nominal_tau_s(),
        **_run_summary(jsb, adapted, getattr(config, "span_m", None)),
        "ideal": _run_summary(ideal, adapted),
        "fidelity": fidelity(jsb, ideal),
    }


SAVE_FLOAT_FORMAT = "%.6g"  # six significant digits: 1 mm at 1 km, 0.01 deg, 1e-6 rad
SAVED_EXTRAS = (  # per aircraft, the plants' logs (aircraft.plant.JSBSimPlant.extras)
    ("airspeed_mps", None), ("cas_mps", None), ("alpha_rad", None), ("beta_rad", None),
    ("bank_rad", None), ("pitch_rad", None), ("load_factor", None), ("throttle", None),
    ("elevator_rad", None), ("aileron_rad", None), ("rudder_rad", None), ("clipped", None),
    ("clip_mps2", None), ("a_t_c_mps2", None), ("n_c", None), ("phi_c_rad", None),
    ("wind_steady_mps", "enu"), ("wind_gust_mps", "enu"), ("wind_turbulence_mps", "enu"),
    ("achieved_mps2", "enu"),
)  # fmt: skip


def run_table(run: Run):
    """One run as a DataFrame, one row per sample: states, commands and the plant's logs.

    Columns: ``t_s``; per aircraft ``uavI_`` (``uav0`` the leader) position and velocity
    (ENU), per follower its command ``u`` (ENU); and, for an aircraft plant, per aircraft what
    :data:`SAVED_EXTRAS` lists (true and calibrated airspeed, alpha, sideslip, bank, pitch, load
    factor, throttle, surface positions, the clipped command, the wind's steady, gust and
    turbulence parts, the achieved acceleration), logged at each control period's start (the
    last sample has none: empty).
    """
    import pandas as pd

    k = len(run.t_s)
    cols: dict[str, np.ndarray] = {"t_s": run.t_s}
    states = np.concatenate([run.x0[:, None], run.x], axis=1)
    for i in range(states.shape[1]):
        for j, name in enumerate(("px_m", "py_m", "pz_m", "vx_mps", "vy_mps", "vz_mps")):
            cols[f"uav{i}_{name}"] = states[:, i, j]
    for i in range(run.u_mps2.shape[1]):
        for j, axis in enumerate("xyz"):
            cols[f"uav{i + 1}_u{axis}_mps2"] = run.u_mps2[:, i, j]
    ex = run.extras
    for key, kind in SAVED_EXTRAS:
        if key not in ex or not isinstance(ex[key], np.ndarray):
            continue
        values = np.asarray(ex[key], float)
        padded = np.full((k, *values.shape[1:]), np.nan)
        padded[: min(k, len(values))] = values[:k]
        for i in range(padded.shape[1]):
            if kind == "enu":
                stem, unit = key.rsplit("_", 1)
                for j, axis in enumerate(("east", "north", "up")):
                    cols[f"uav{i}_{stem}_{axis}_{unit}"] = padded[:, i, j]
            else:
                cols[f"uav{i}_{key}"] = padded[:, i]
    return pd.DataFrame(cols)


def save_runs(folder: Path, runs: dict[str, Run]) -> None:
    """Write each run's :func:`run_table` as CSV (``%.6g``) into ``folder``, NAME.csv each.

    Each file is written whole under a temporary name, then renamed (never through a link).
    """
    out = OutputFolder(folder)
    for name, run in runs.items():
        text = run_table(run).to_csv(index=False, float_format=SAVE_FLOAT_FORMAT)
        out.write_text(f"{safe_name(name)}.csv", text)
