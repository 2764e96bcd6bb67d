"""Ideal-model throughput: vectorised batches of paper-scenario runs vs the same runs one by one.

Measured side by side in one invocation: (1) the runs one at a time in this process, (2) the
same runs as one vectorised batch in this process, (3) the batch split over ``--workers``
processes (each a vectorised batch). Targets (issue 2): batch >= 20x one-at-a-time and
>= 200 runs/s on the 2-core machine. ``--json`` prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from wingman.validation.loop.scenario import load_scenario
from wingman.validation.loop.simulate import simulate_summaries
from wingman.validation.studies.workers import process_pool


def _batch(args: tuple[str, list[int]]) -> list[dict]:
    name, seeds = args
    return simulate_summaries(load_scenario(name), seeds=seeds)


def measure(n_batch: int, n_single: int, scenario: str, workers: int) -> dict[str, float]:
    s = load_scenario(scenario)
    seeds = list(range(n_batch))
    t0 = time.perf_counter()
    single = [simulate_summaries(s, seeds=[k])[0] for k in range(n_single)]
    t_single = time.perf_counter() - t0
    t0 = time.perf_counter()
    batch = simulate_summaries(s, seeds=seeds)
    t_batch = time.perf_counter() - t0
    with process_pool(workers) as pool:
        pool.submit(sum, [0]).result()  # start the workers before timing
        chunks = [(scenario, seeds[w::workers]) for w in range(workers)]
        t0 = time.perf_counter()
        parts = list(pool.map(_batch, chunks))
        t_pool = time.perf_counter() - t0
    for k in range(n_single):  # every path must compute the same runs, bit for bit
        pooled = parts[k % workers][k // workers]
        for key in ("iae", "itae"):
            assert batch[k][key] == single[k][key] == pooled[key], (k, key)
    single_rate = n_single / t_single
    return {
        "runs_per_s": n_batch / t_pool,
        "ratio": (n_batch / t_pool) / single_rate,
        "batch_one_process_runs_per_s": n_batch / t_batch,
        "ratio_one_process": (n_batch / t_batch) / single_rate,
        "single_runs_per_s": single_rate,
        "workers": workers,
        "n_batch": n_batch,
        "n_single": n_single,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--batch", type=int, default=400)
    parser.add_argument("--single", type=int, default=10)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--scenario", default="paper")
    args = parser.parse_args()
    res = measure(args.batch, args.single, args.scenario, args.workers)
    if args.json:
        print(json.dumps(res))
        return 0
    print(f"ideal model, scenario {args.scenario}, {args.batch} runs in the batch")
    print(f"  one at a time          {res['single_runs_per_s']:8.1f} runs/s")
    print(
        f"  batch, 1 process       {res['batch_one_process_runs_per_s']:8.1f} runs/s"
        f"  ratio {res['ratio_one_process']:5.1f}x"
    )
    print(
        f"  batch, {args.workers} processes     {res['runs_per_s']:8.1f} runs/s"
        f"  ratio {res['ratio']:5.1f}x   (targets: >= 20x, >= 200 runs/s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
