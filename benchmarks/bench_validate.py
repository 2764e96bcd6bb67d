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

The JSBSim share: on the local pool, whose workers are forked from this process, every
``JSBSimAircraft.run`` (JSBSim's own integration steps, the inner-loop system in them) and
every JSBSim plant's life (trim, loop and Python around the steps, from construction to
``close``) are timed in the workers (a meter installed before the pool forks; each worker
writes its totals to a file every 2000 calls, so at most that many calls per worker are
missed). What remains of the CPU time is the ideal model, the point mass, the pages and the
set-up: the floor that no leaner JSBSim step can go under is that plus JSBSim's integration,
divided by the cores the pool keeps busy.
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

from wingman.aircraft.adapter import JSBSimAircraft
from wingman.aircraft.plant import JSBSimPlant
from wingman.validation.studies import validate as v


def _cpu_s() -> float:
    """User + system time of this process and of its finished children (the pools' workers)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


class _JSBSimMeter:
    """Times JSBSim's integration and the JSBSim plants' lives in this process and its forks."""

    KEYS = ("integration_s", "aircraft_steps", "plants_s", "plants_python_s", "plants")

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.totals = dict.fromkeys(self.KEYS, 0.0)
        self._saved = (JSBSimAircraft.run, JSBSimPlant.__init__, JSBSimPlant.close)
        self._calls = 0

    def _reset(self) -> None:  # in a fork: count its own work only, not its parent's
        self.totals = dict.fromkeys(self.KEYS, 0.0)
        self._calls = 0

    def _dump(self) -> None:
        path = self.folder / f"{os.getpid()}.json"
        path.write_text(json.dumps(self.totals))

    def __enter__(self) -> _JSBSimMeter:
        meter, (run, init, close) = self, self._saved

        def timed_run(ac, steps: int) -> None:
            t0 = time.perf_counter()
            run(ac, steps)
            meter.totals["integration_s"] += time.perf_counter() - t0
            meter.totals["aircraft_steps"] += steps
            meter._calls += 1
            if meter._calls % 2000 == 0:
                meter._dump()

        def timed_init(plant, *args, **kwargs) -> None:
            plant._metered_from = (time.perf_counter(), meter.totals["integration_s"])
            init(plant, *args, **kwargs)

        def timed_close(plant) -> None:
            close(plant)
            start = plant.__dict__.pop("_metered_from", None)
            if start is not None:  # one plant at a time per process: its steps are in between
                life = time.perf_counter() - start[0]
                meter.totals["plants_s"] += life
                meter.totals["plants_python_s"] += life - (meter.totals["integration_s"] - start[1])
                meter.totals["plants"] += 1
                meter._dump()

        os.register_at_fork(after_in_child=self._reset)
        JSBSimAircraft.run, JSBSimPlant.__init__, JSBSimPlant.close = (
            timed_run,
            timed_init,
            timed_close,
        )
        return self

    def __exit__(self, *exc) -> None:
        JSBSimAircraft.run, JSBSimPlant.__init__, JSBSimPlant.close = self._saved
        self._dump()
        files = [json.loads(p.read_text()) for p in self.folder.glob("*.json")]
        self.totals = {k: sum(f[k] for f in files) for k in self.KEYS}


def _timed(workers: int, scheduler: str | None = None, full: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        load = os.getloadavg()[0]
        (Path(tmp) / "meter").mkdir()
        meter = _JSBSimMeter(Path(tmp) / "meter")
        start, cpu = time.perf_counter(), _cpu_s()
        with redirect_stderr(StringIO()), meter:
            summary = v.validate(
                Path(tmp) / "out",
                quick=not full,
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
    jsb = meter.totals if scheduler is None else None  # Dask's workers are not forks
    if jsb is not None:
        cores = cpu / wall  # what the pool kept busy
        jsb = {
            **jsb,
            "share_of_cpu": jsb["integration_s"] / cpu,
            "us_per_aircraft_step": 1e6 * jsb["integration_s"] / max(jsb["aircraft_steps"], 1),
            "rest_cpu_s": cpu - jsb["plants_s"],
            "floor_wall_s": (cpu - jsb["plants_python_s"]) / cores,
        }
    return {
        "set": "full" if full else "quick",
        "workers": workers if scheduler is None else f"dask LocalCluster of {workers}",
        "wall_s": wall,
        "cpu_s": cpu,
        "jsbsim": jsb,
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
    parser.add_argument(
        "--full", action="store_true", help="also time the full set on 2 workers (about 14 min)"
    )
    args = parser.parse_args()
    res = {"quick": [_timed(w) for w in args.workers], "full": full_set()}
    if args.full:
        res["full"]["timed"] = _timed(2, full=True)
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
    for r in [*res["quick"], *([res["full"]["timed"]] if args.full else [])]:
        w, s = r["work"], r["split_s"]
        name, target = ("--quick", "75 s") if r["set"] == "quick" else ("(full)", "8 min")
        print(
            f"validate {name}, {r['workers']} workers: {r['wall_s']:.0f} s (target < {target}), "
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
        if (j := r["jsbsim"]) is not None:
            print(
                f"  JSBSim's integration {j['integration_s']:.0f} s of CPU "
                f"({j['share_of_cpu']:.0%}; {j['aircraft_steps'] / 1e6:.1f} M aircraft-steps at "
                f"{j['us_per_aircraft_step']:.1f} us), the Python around it in "
                f"{j['plants']:.0f} JSBSim plants {j['plants_python_s']:.0f} s, the rest "
                f"(ideal, point mass, pages, set-up) {j['rest_cpu_s']:.0f} s: with no Python "
                f"around JSBSim's steps at all, {j['floor_wall_s']:.0f} s"
            )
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
