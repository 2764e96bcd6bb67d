"""Monte Carlo throughput: the smoke spec on 1 and 2 local processes and a 2-worker Dask cluster.

Same runs on each path. Prints runs per minute, the ratio Dask / local (2 workers), and the
per-run overhead: wall time x workers minus the runs' own time, over the runs' own time
(scheduling, pickling, parquet writes, process start). Targets (issue 6): Dask within 10 % of
the local pool; overhead under 5 % of a run's own time. ``--json`` prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from wingman.validation.studies import montecarlo as mc


def _timed(spec, folder: Path, workers: int | None = None, scheduler: str | None = None):
    start = time.perf_counter()
    mc.run_batch(spec, folder, workers, scheduler, progress=False)
    wall = time.perf_counter() - start
    df = mc.read_results(folder)
    own = float(df["run_time_s"].sum())
    n_workers = workers or 2
    return {
        "runs_per_min": 60 * len(df) / wall,
        "wall_s": wall,
        "run_time_s": own,
        "overhead_fraction": (wall * n_workers - own) / own,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--spec", default="smoke")
    parser.add_argument("--n", type=int, default=64)
    args = parser.parse_args()
    from distributed import LocalCluster

    spec = mc.load_spec(args.spec, args.n)
    with tempfile.TemporaryDirectory() as tmp:
        res = {
            "local_1": _timed(spec, Path(tmp) / "l1", workers=1),
            "local_2": _timed(spec, Path(tmp) / "l2", workers=2),
        }
        with LocalCluster(
            n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
        ) as cluster:
            res["dask_2"] = _timed(spec, Path(tmp) / "d2", scheduler=cluster.scheduler_address)
    res["dask_over_local"] = res["dask_2"]["runs_per_min"] / res["local_2"]["runs_per_min"]
    if args.json:
        print(json.dumps(res))
        return 0
    print(f"Monte Carlo {args.spec}, {args.n} samples x {len(spec.plants)} plants:")
    for key in ("local_1", "local_2", "dask_2"):
        r = res[key]
        print(
            f"  {key:8s} {r['runs_per_min']:8.1f} runs/min  wall {r['wall_s']:6.1f} s  "
            f"overhead {100 * r['overhead_fraction']:5.1f} % of the runs' own time"
        )
    print(
        f"  Dask / local (2 workers): {res['dask_over_local']:.2f} (target >= 0.90); "
        "overhead target < 5 %"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
