"""JSBSim closed loop vs bare ``fdm.run()``: the cost of everything Wingman adds per step.

The closed loop is ``wingman fly small-signal`` on the JSBSim plant only (observer, controller,
delay lines, Appendix A inversion, inner loops and every JSBSim step of 5 aircraft); the bare
loop runs ``fdm.run()`` on 5 trimmed aircraft for the same number of steps, in the same process.
Both inner-loop paths are measured: the JSBSim system (``inner_loops.xml``, the default) and the
reference Python loops; and two ceilings for any controller written around them, both with a
fixed command and no observer or controller: the 5 aircraft with the system alone ("floor"),
and the whole JSBSim plant of the loop (``JSBSimPlant.advance``: leader autopilot, commands,
state reads, envelope checks, logs; "plant only"). Every timing starts with the aircraft trimmed
(loading and trimming are not steps). Runs are interleaved and repeated; the medians are
reported.
``--json`` prints ``{"closed_loop_steps_per_s", "bare_steps_per_s", "ratio"}`` for the default
path (steps are aircraft-steps), the same for the Python path, and the two ceilings' ratios
(``system_floor_ratio``, ``plant_only_ratio``), and the closed loop's time per control period
split into JSBSim, the plant's Python and the loop's (``split_per_period_us``). Target (issue
29): ratio >= 0.45.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time

import numpy as np
from wingman.aircraft.adapter import JSBSimAircraft
from wingman.aircraft.inner_loops import system_parameters
from wingman.aircraft.plant import JSBSimPlant
from wingman.validation.loop.flight import FDM_DT_S, adapt_to_aircraft, jsbsim_factory
from wingman.validation.loop.parts import plant_parts
from wingman.validation.loop.scenario import load_aircraft, load_scenario
from wingman.validation.loop.simulate import simulate

PATHS = ("system", "python")


def _closed_s(scenario, config, inner_loops: str) -> float:
    """Seconds from the trimmed plant to the recorded runs (set-up excluded, as for bare)."""
    factory, built = jsbsim_factory(scenario, config, inner_loops), []

    def timed_factory(parts):
        plant = factory(parts)
        built.append(time.perf_counter())
        return plant

    run = simulate(scenario, timed_factory)[0]
    elapsed = time.perf_counter() - built[0]
    if run.failure is not None:  # a shorter run would inflate the steps per second
        raise RuntimeError(f"the benchmark run left the envelope: {run.failure}")
    if len(run.t_s) != scenario.n_steps + 1:  # the rates count the horizon's steps
        raise RuntimeError(f"the benchmark run flew {len(run.t_s) - 1} steps, not the horizon's")
    return elapsed


def _split_us(scenario, config) -> dict[str, float]:
    """Microseconds per control period of the closed loop: JSBSim's steps (the inner-loop
    system in them), the JSBSim plant's Python around them, and the loop (observer, law,
    delay lines, criterion), from one run with ``run`` and ``advance`` timed."""
    spent = {"jsbsim": 0.0, "advance": 0.0}
    run, advance = JSBSimAircraft.run, JSBSimPlant.advance

    def timed_run(ac, steps: int) -> None:
        t0 = time.perf_counter()
        run(ac, steps)
        spent["jsbsim"] += time.perf_counter() - t0

    def timed_advance(plant, u) -> None:
        t0 = time.perf_counter()
        advance(plant, u)
        spent["advance"] += time.perf_counter() - t0

    JSBSimAircraft.run, JSBSimPlant.advance = timed_run, timed_advance
    try:
        total = _closed_s(scenario, config, "system")
    finally:
        JSBSimAircraft.run, JSBSimPlant.advance = run, advance
    per = 1e6 / scenario.n_steps
    return {
        "jsbsim_us": spent["jsbsim"] * per,
        "plant_python_us": (spent["advance"] - spent["jsbsim"]) * per,
        "loop_us": (total - spent["advance"]) * per,
    }


def _trimmed(config, seed: int) -> JSBSimAircraft:
    return JSBSimAircraft(
        config.model,
        FDM_DT_S,
        math.radians(47),
        math.radians(8),
        config.trim.altitude_m,
        config.trim.speed_mps,
        math.radians(90),
        config.trim.mixture,
        seed,
        trim_solver=config.trim.solver,
    )


def _bare_s(config, n_aircraft: int, steps: int) -> float:
    fleet = [_trimmed(config, i) for i in range(n_aircraft)]
    t0 = time.perf_counter()
    for _ in range(steps):
        for ac in fleet:
            ac.fdm.run()
    elapsed = time.perf_counter() - t0
    for ac in fleet:
        ac.close()
    return elapsed


def _floor_s(config, n_aircraft: int, steps: int, steps_per_period: int) -> float:
    """JSBSim plus the inner-loop system alone: a fixed command each period, no controller."""
    fleet = [_trimmed(config, i) for i in range(n_aircraft)]
    dt_s = steps_per_period * FDM_DT_S
    for ac in fleet:
        ac.engage_inner_loops(
            system_parameters(config, ac.trim_controls, dt_s, ac.gravity, ac.mass_kg)
        )
    t0 = time.perf_counter()
    for _ in range(steps // steps_per_period):
        for ac in fleet:
            ac.command(0.1, 0.0, 0.0)
            ac.run(steps_per_period)
    elapsed = time.perf_counter() - t0
    for ac in fleet:
        ac.close()
    return elapsed


def _plant_only_s(scenario, config) -> float:
    """The JSBSim plant of the loop with zero follower commands: no observer, controller, delay."""
    plant = jsbsim_factory(scenario, config)(plant_parts(scenario))
    u = np.zeros((1, scenario.n_followers, 3))
    t0 = time.perf_counter()
    for _ in range(scenario.n_steps):
        plant.advance(u)
    elapsed = time.perf_counter() - t0
    plant.close()
    return elapsed


def measure(
    scenario: str, aircraft: str, horizon_s: float, rate_hz: int, repeats: int
) -> dict[str, float]:
    """Median aircraft-steps per second of each closed-loop path and of the bare loop."""
    config = load_aircraft(aircraft)
    # the cap at the horizon: an undecided verdict would fly on past it, steps bare does not fly
    overrides = {
        "simulation.horizon_s": horizon_s,
        "simulation.rate_hz": rate_hz,
        "criterion.cap_s": horizon_s,
    }
    s = adapt_to_aircraft(load_scenario(scenario, overrides), config)
    n_aircraft = s.n_followers + 1
    steps = round(horizon_s / FDM_DT_S)
    times: dict[str, list[float]] = {name: [] for name in ("bare", "floor", "plant", *PATHS)}
    for _ in range(repeats):
        times["bare"].append(_bare_s(config, n_aircraft, steps))
        times["floor"].append(_floor_s(config, n_aircraft, steps, round(1 / (rate_hz * FDM_DT_S))))
        times["plant"].append(_plant_only_s(s, config))
        for path in PATHS:
            times[path].append(_closed_s(s, config, path))
    rate = {name: n_aircraft * steps / statistics.median(t) for name, t in times.items()}
    splits = [_split_us(s, config) for _ in range(repeats)]
    return {
        "split_per_period_us": {k: statistics.median(d[k] for d in splits) for k in splits[0]},
        "closed_loop_steps_per_s": rate["system"],
        "bare_steps_per_s": rate["bare"],
        "ratio": rate["system"] / rate["bare"],
        "python_loops_steps_per_s": rate["python"],
        "python_loops_ratio": rate["python"] / rate["bare"],
        "system_floor_ratio": rate["floor"] / rate["bare"],
        "plant_only_ratio": rate["plant"] / rate["bare"],
        "repeats": repeats,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--scenario", default="small-signal")
    parser.add_argument("--aircraft", default="c172p")
    parser.add_argument("--horizon", type=float, default=60.0)
    parser.add_argument("--rate", type=int, default=60, help="control rate in Hz")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    res = measure(args.scenario, args.aircraft, args.horizon, args.rate, args.repeats)
    if args.json:
        print(json.dumps(res))
        return 0
    print(
        f"JSBSim at 120 Hz, control at {args.rate} Hz, 5 x {args.aircraft}, {args.scenario}, "
        f"{args.horizon:.0f} s, median of {args.repeats}:"
    )
    print(f"  bare run()                 {res['bare_steps_per_s']:10.0f} aircraft-steps/s")
    print(
        f"  closed loop, JSBSim system {res['closed_loop_steps_per_s']:10.0f}   "
        f"ratio {res['ratio']:.2f} (target >= 0.45)"
    )
    print(
        f"  closed loop, Python loops  {res['python_loops_steps_per_s']:10.0f}   "
        f"ratio {res['python_loops_ratio']:.2f}"
    )
    print("  ceilings, fixed command and no observer or controller:")
    print(f"    JSBSim + system            ratio {res['system_floor_ratio']:.2f}")
    print(f"    the whole JSBSim plant     ratio {res['plant_only_ratio']:.2f}")
    split = res["split_per_period_us"]
    print(
        f"  per control period ({1 + load_scenario(args.scenario).n_followers} aircraft): "
        f"JSBSim {split['jsbsim_us']:.0f} us, the plant's Python {split['plant_python_us']:.0f}, "
        f"the loop {split['loop_us']:.0f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
