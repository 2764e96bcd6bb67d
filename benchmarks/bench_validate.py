"""``wingman validate --quick`` wall time, its split and its work rate; the full set's size.

Runs the quick validation set from an empty cache (``--workers`` 2 by default; ``--workers 1
2`` gives the ratio in one run) and prints per run: the wall time of the whole command (the
pages included), its split (setup; the tasks with the margin searches beside them on one
pool; summary and pages), the tasks and margin runs it flew (JSBSim, the point mass that
located the guided searches, the ideal model and point-mass searches) and tasks and runs per
second, and the time in the workers by kind of work (``work_s`` of the summary). Then the
full set's task count and margin axes, from its definition (nothing is
flown). The machine's load average is printed beside, and the CPU time (user + system, the
workers' included), as a shared machine's wall times mean little without them. Targets
(issue 29): quick under 75 s, full under 8 min on 2 cores. ``--dask K`` adds the same on a Dask
LocalCluster of K processes (with its ratio to K local workers). ``--json`` prints one JSON
object.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import tempfile
import time
from contextlib import redirect_stderr
from io import StringIO
from pathlib import Path

from wingman.validation.studies import validate as v


def _cpu_s() -> float:
    """User + system time of this process and of its finished children (the pools' workers)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _timed(workers: int, scheduler: str | None = None) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        load = os.getloadavg()[0]
        start, cpu = time.perf_counter(), _cpu_s()
        with redirect_stderr(StringIO()):
            summary = v.validate(
                Path(tmp) / "out",
                quick=True,
                workers=workers,
                cache_dir=Path(tmp) / "cache",
                scheduler=scheduler,
            )
        wall, cpu = time.perf_counter() - start, _cpu_s() - cpu
    timing, work = summary["timing_s"], summary["work"]
    runs = (
        work["tasks_distinct"]
        + work["margin_runs_jsbsim"]
        + work["margin_runs_locator"]
        + work["margin_runs_cheap"]
    )
    return {
        "workers": workers if scheduler is None else f"dask LocalCluster of {workers}",
        "wall_s": wall,
        "cpu_s": cpu,
        "split_s": {**timing, "summary_and_pages_s": wall - sum(timing.values())},
        "work": work,
        "work_s": summary.get("work_s", {}),
        "tasks_per_s": work["tasks_distinct"] / timing["tasks_and_margins_s"],
        "runs_per_s": runs / wall,
        "load_average_1min_before": load,
    }


def _timed_on_dask(workers: int) -> dict:
    """The same on a Dask LocalCluster of ``workers`` one-thread processes (its CPU not counted:
    the cluster's processes are not this process's children until it closes)."""
    from distributed import LocalCluster

    with (
        redirect_stderr(StringIO()),
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            host="127.0.0.1",
            dashboard_address=None,
            processes=True,
        ) as cluster,
    ):
        return _timed(workers, cluster.scheduler_address)


def full_set() -> dict:
    """The full validation set's size, from its definition."""
    vset = v.validation_set(False, [], [])
    return {
        "tasks": len(v.tasks_for(vset)),
        "aircraft": len(vset.aircraft),
        "margin_axes": list(vset.margin_axes),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--workers", type=int, nargs="+", default=[2])
    parser.add_argument("--dask", type=int, metavar="K", help="also on a LocalCluster of K")
    args = parser.parse_args()
    res = {"quick": [_timed(w) for w in args.workers], "full": full_set()}
    if len(res["quick"]) > 1:
        walls = {r["workers"]: r["wall_s"] for r in res["quick"]}
        res["speedup"] = walls[min(walls)] / walls[max(walls)]
    if args.dask:
        local = {r["workers"]: r["wall_s"] for r in res["quick"]}.get(args.dask)
        res["quick"].append(_timed_on_dask(args.dask))
        if local is not None:
            res["dask_over_local"] = res["quick"][-1]["wall_s"] / local
    if args.json:
        print(json.dumps(res))
        return 0
    for r in res["quick"]:
        w, s = r["work"], r["split_s"]
        print(
            f"validate --quick, {r['workers']} workers: {r['wall_s']:.0f} s (target < 75 s), "
            f"CPU {r['cpu_s']:.0f} s (load average {r['load_average_1min_before']:.1f} before)"
        )
        print("  split: " + ", ".join(f"{k.removesuffix('_s')} {t:.0f} s" for k, t in s.items()))
        print(
            f"  {w['tasks']} tasks ({w['tasks_distinct']} distinct runs, "
            f"{r['tasks_per_s']:.2f}/s), {w['margin_searches']} margin "
            f"searches: {w['margin_runs_jsbsim']} JSBSim runs, {w['margin_runs_locator']} "
            f"point-mass locator runs, {w['margin_runs_cheap']} ideal/point-mass runs; "
            f"{r['runs_per_s']:.2f} tasks+runs/s"
        )
        for part, by_kind in r["work_s"].items():  # time in the workers, by kind of work
            print(f"  {part}: " + ", ".join(f"{k} {t:.0f} s" for k, t in by_kind.items()))
    if "speedup" in res:
        print(f"  speedup {min(args.workers)} -> {max(args.workers)} workers: {res['speedup']:.2f}")
    if "dask_over_local" in res:
        print(f"  Dask LocalCluster over local pool, wall time: {res['dask_over_local']:.2f}")
    f = res["full"]
    print(
        f"full validate: {f['tasks']} tasks on {f['aircraft']} aircraft, margin axes "
        f"{', '.join(f['margin_axes'])} (target < 8 min on 2 cores)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
