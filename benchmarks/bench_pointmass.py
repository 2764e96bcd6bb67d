"""Batched point-mass runs against JSBSim runs of the same scenario, in one process (issue 14).

The point mass (:class:`aircraft.pointmass.PointMassPlant`, the Appendix A twin identified from
the airframe) flies ``--runs`` runs of the scenario in one batch through the simulation loop
(:func:`validation.loop.simulate.simulate_summaries`: the same loop as ``simulate``, keeping the
scalar metrics so that memory does not grow with the batch); JSBSim
(:func:`validation.loop.flight.jsbsim_factory`) flies ``--jsbsim-runs`` runs one after the
other. Every timing starts once the plant is built (JSBSim's load and trim, the point mass's
tables are not steps), as in ``bench_flight.py``; both sides are repeated and the medians kept.
``--json`` prints ``{"runs_per_s", "jsbsim_runs_per_s", "ratio", ...}``. Target: ratio >= 50
(the point mass is how a user sweeps thousands of cases before paying for JSBSim).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

from wingman.validation.loop.flight import adapt_to_aircraft, jsbsim_factory
from wingman.validation.loop.flight import pointmass_factory as flight_pointmass_factory
from wingman.validation.loop.scenario import Scenario, load_aircraft, load_scenario
from wingman.validation.loop.simulate import simulate_summaries


def pointmass_factory(config):
    """The loop's point-mass factory, without the per-step logs (a large batch)."""
    return flight_pointmass_factory(config, log=False)


def _timed(scenario: Scenario, factory, n_runs: int) -> tuple[float, list[dict]]:
    """Seconds from the built plant to the summaries of ``n_runs`` runs in one batch."""
    built: list[float] = []

    def timed_factory(parts):
        plant = factory(parts)
        built.append(time.perf_counter())
        return plant

    results = simulate_summaries(scenario, timed_factory, seeds=list(range(n_runs)))
    return time.perf_counter() - built[0], results


def measure(
    scenario: str, aircraft: str, runs: int, jsbsim_runs: int, repeats: int
) -> dict[str, float]:
    """Runs per second of each plant (medians over ``repeats``) and their ratio."""
    config = load_aircraft(aircraft)
    s = adapt_to_aircraft(load_scenario(scenario), config)
    pm_s, jsb_s = [], []
    pm_iae = jsb_iae = float("nan")
    for _ in range(repeats):
        seconds, results = _timed(s, pointmass_factory(config), runs)
        pm_s.append(seconds / runs)
        pm_iae = sum(results[0]["iae"].values())
        one = []
        for _ in range(jsbsim_runs):
            seconds, results = _timed(s, jsbsim_factory(s, config), 1)
            one.append(seconds)
            jsb_iae = sum(results[0]["iae"].values())
        jsb_s.append(statistics.median(one))
    pm_rate, jsb_rate = 1.0 / statistics.median(pm_s), 1.0 / statistics.median(jsb_s)
    return {
        "runs_per_s": pm_rate,
        "jsbsim_runs_per_s": jsb_rate,
        "ratio": pm_rate / jsb_rate,
        "scenario": scenario,
        "aircraft": aircraft,
        "batch_runs": runs,
        "jsbsim_runs": jsbsim_runs,
        "repeats": repeats,
        "horizon_s": s.simulation.horizon_s,
        "pointmass_summed_iae": pm_iae,
        "jsbsim_summed_iae": jsb_iae,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--aircraft", default="c172p")
    parser.add_argument("--runs", type=int, default=1024, help="point-mass runs in the batch")
    parser.add_argument("--jsbsim-runs", type=int, default=2, help="JSBSim runs per repeat")
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    res = measure(args.scenario, args.aircraft, args.runs, args.jsbsim_runs, args.repeats)
    if args.json:
        print(json.dumps(res))
        return 0
    print(
        f"{args.scenario} on {args.aircraft} ({res['horizon_s']:.0f} s): point mass "
        f"{res['runs_per_s']:.1f} runs/s (batch of {args.runs}), JSBSim "
        f"{res['jsbsim_runs_per_s']:.2f} runs/s: ratio {res['ratio']:.0f} (target >= 50)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
