"""Cost of a run and exact delay margin against the number of followers N (issue 16.4).

The ``scale`` scenario (a chained vee from the formation generator, every gain 5.5) flies one
run for each N on the ideal model and the c172p's point mass (N up to 64) and on JSBSim (N up to
16, one FDM per aircraft); each timing starts once the plant is built (JSBSim's load and trim
are not steps) and is the median over ``--repeats``. Then, for each generated graph (chain,
ring, k-nearest with k = 2, complete), the exact delay margin of Eq. 13 (continuous) and of the
loop as sampled at 60 Hz against N. ``--json`` prints every row.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

from wingman.controllers.stability import discrete_delay_margin, exact_delay_margin
from wingman.validation.loop.flight import adapt_to_aircraft, jsbsim_factory, pointmass_factory
from wingman.validation.loop.plants import IdealPlant
from wingman.validation.loop.scenario import load_aircraft, load_scenario
from wingman.validation.loop.simulate import simulate_summaries
from wingman.validation.studies.certify import closed_loop

GRAPHS = ("chain", "ring", "k_nearest", "complete")


def run_seconds(count: int, plant: str, repeats: int) -> float:
    """Median seconds of one run of ``scale`` with ``count`` followers, from the built plant."""
    s = load_scenario("scale", {"formation.count": count})
    if plant == "ideal":
        factory = IdealPlant
    else:
        config = load_aircraft("c172p")
        s = adapt_to_aircraft(s, config)
        build = pointmass_factory if plant == "pointmass" else jsbsim_factory
        factory = build(s, config) if plant == "jsbsim" else build(s, config, log=False)
    seconds = []
    for _ in range(repeats):
        built: list[float] = []

        def timed(scenario, n, factory=factory, built=built):
            plant_ = factory(scenario, n)
            built.append(time.perf_counter())
            return plant_

        simulate_summaries(s, timed)
        seconds.append(time.perf_counter() - built[0])
    return statistics.median(seconds)


def margins(count: int, graph: str) -> tuple[float, float]:
    """Exact continuous and sampled delay margins (s) of ``scale`` with this N and graph."""
    s = load_scenario("scale", {"formation.count": count, "topology.graph": graph})
    loop = closed_loop(s)
    return exact_delay_margin(loop)[0], discrete_delay_margin(loop, s.dt_s).margin_s


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--counts", default="4,8,16,32,64")
    parser.add_argument("--jsbsim-counts", default="4,8,16")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    counts = [int(c) for c in args.counts.split(",")]
    jsb_counts = [int(c) for c in args.jsbsim_counts.split(",") if c]
    cost = []
    for plant, ns in (("ideal", counts), ("pointmass", counts), ("jsbsim", jsb_counts)):
        repeats = 1 if plant == "jsbsim" else args.repeats
        for n in ns:
            cost.append({"plant": plant, "followers": n, "seconds": run_seconds(n, plant, repeats)})
            if not args.json:
                row = cost[-1]
                print(f"{plant:9s} N={n:3d}: {row['seconds']:7.2f} s per 60 s run", flush=True)
    margin_rows = []
    for graph in GRAPHS:
        for n in counts:
            exact_s, sampled_s = margins(n, graph)
            margin_rows.append(
                {"graph": graph, "followers": n, "exact_s": exact_s, "sampled_s": sampled_s}
            )
            if not args.json:
                print(f"{graph:9s} N={n:3d}: exact {exact_s:.3f} s, sampled {sampled_s:.3f} s")
    if args.json:
        print(json.dumps({"cost": cost, "margins": margin_rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
