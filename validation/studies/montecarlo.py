"""Monte Carlo over delays, gusts, turbulence, initial errors and gains (``wingman montecarlo``).

A spec (``validation/montecarlo/NAME.toml`` or a path) names a base scenario, the plants, the
number of samples, a master seed and the distributions. Sample ``k`` draws from its own
generator, ``SeedSequence(seed, spawn_key=(k,))``, so it is the same whatever N, the worker count
or the order; every plant flies the same sample. Runs execute in chunks on a local process pool
or on a ``dask.distributed`` cluster; each finished chunk is written as its own parquet part
(written to a temporary name, then renamed), so a killed batch loses no finished run, and
``--resume`` skips the (sample, plant) pairs already stored.
"""

from __future__ import annotations

import math
import os
import time
import traceback
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from validation.loop.scenario import ScenarioError, builtin_aircraft, load_scenario, read_toml

HELD_M = 5.0  # a formation "holds" if the run stays in the envelope and ends within this
CHUNK = 4  # runs per task: keeps scheduling overhead small against a run's own time
DISTRIBUTIONS = ("uniform", "choice", "normal_perturbation", "horizontal_direction")
TURBULENCE_SEVERITY = {"light": 3, "moderate": 4, "severe": 6}


@dataclass(frozen=True)
class Vary:
    """One sampled scenario key and its distribution.

    ``uniform(low, high)`` (for ``delay.link_extra_s`` one draw per follower link),
    ``choice(values)``, an additive ``normal_perturbation(sigma)`` of a numeric (array) key, or a
    random ``horizontal_direction`` (unit vector).
    """

    key: str
    dist: str
    low: float = 0.0
    high: float = 0.0
    values: tuple = ()
    sigma: float = 0.0


@dataclass(frozen=True)
class Spec:
    """A Monte Carlo batch: base scenario, plants, N, master seed, distributions."""

    name: str
    base: str
    plants: tuple[str, ...]
    n: int
    seed: int
    vary: tuple[Vary, ...]
    overrides: dict


def load_spec(name_or_path: str, n: int | None = None) -> Spec:
    """Load and check a spec; ``n`` overrides its sample count."""
    folder = resources.files("validation") / "montecarlo"
    t, where = read_toml(name_or_path, folder, "Monte Carlo spec")
    known = {"name", "base", "plants", "n", "seed", "vary", "set"}
    if set(t) - known:
        raise ScenarioError(f"{where}: unknown key(s) {sorted(set(t) - known)}")
    count = t.get("n", 100) if n is None else n
    if not isinstance(count, int) or count < 1:
        raise ScenarioError(f"{where}: n must be a positive integer, got {count!r}")
    plants = tuple(t.get("plants", ["ideal"]))
    for p in plants:
        if p != "ideal" and p not in builtin_aircraft():
            raise ScenarioError(f"{where}: unknown plant {p!r} (ideal or an aircraft)")
    vary = []
    for i, v in enumerate(t.get("vary", [])):
        where_v = f"{where}: vary[{i}]"
        if v.get("dist") not in DISTRIBUTIONS:
            raise ScenarioError(
                f"{where_v}: unknown distribution {v.get('dist')!r} "
                f"(one of {', '.join(DISTRIBUTIONS)})"
            )
        if set(v) - {"key", "dist", "low", "high", "values", "sigma"} or "key" not in v:
            raise ScenarioError(
                f"{where_v}: needs key and dist; unknown: "
                f"{sorted(set(v) - {'key', 'dist', 'low', 'high', 'values', 'sigma'})}"
            )
        if v["dist"] == "uniform" and not (v.get("low", 0) <= v.get("high", -1)):
            raise ScenarioError(f"{where_v}: uniform needs low <= high")
        if v["dist"] == "choice" and not v.get("values"):
            raise ScenarioError(f"{where_v}: choice needs values")
        if v["dist"] == "normal_perturbation" and not v.get("sigma", -1) >= 0:
            raise ScenarioError(f"{where_v}: normal_perturbation needs sigma >= 0")
        vary.append(
            Vary(
                v["key"],
                v["dist"],
                float(v.get("low", 0)),
                float(v.get("high", 0)),
                tuple(v.get("values", ())),
                float(v.get("sigma", 0)),
            )
        )
    spec = Spec(
        t.get("name", Path(where).stem),
        t.get("base", "paper"),
        plants,
        count,
        int(t.get("seed", 0)),
        tuple(vary),
        dict(t.get("set", {})),
    )
    for key in [v.key for v in vary] + list(spec.overrides):
        if not _known_key(key):
            raise ScenarioError(f"{where}: {key} is not a scenario key")
    sample_overrides(spec, 0)  # the base scenario must load with the fixed overrides
    return spec


def _known_key(dotted: str) -> bool:
    """Whether ``section.key`` names a field of the scenario (values are checked per run)."""
    import dataclasses
    import typing

    from validation.loop.scenario import Scenario

    section, _, key = dotted.partition(".")
    hints = typing.get_type_hints(Scenario)
    kind = hints.get(section)
    if kind is None or not dataclasses.is_dataclass(kind):
        return False
    return key in {f.name for f in dataclasses.fields(kind)}


def _flatten(value: Any) -> Any:
    return value if not isinstance(value, list) else [_flatten(v) for v in value]


def sample_overrides(spec: Spec, k: int) -> dict[str, Any]:
    """Scenario overrides of sample ``k`` (independent of N, workers and order)."""
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(k,)))
    base = load_scenario(spec.base, spec.overrides)
    out: dict[str, Any] = dict(spec.overrides)
    for v in spec.vary:
        rate = base.simulation.rate_hz
        if v.dist == "uniform" and v.key == "delay.link_extra_s":
            # per-link extra delays: one draw per follower link, on the control grid
            n = base.n_followers
            draws = np.round(rng.uniform(v.low, v.high, (n, n)) * rate) / rate
            np.fill_diagonal(draws, 0.0)
            value = draws.tolist()
        elif v.dist == "uniform":
            value = float(rng.uniform(v.low, v.high))
            if v.key == "delay.tau_s":  # a fixed delay must lie on the control grid
                value = round(value * rate) / rate
                out["delay.kind"] = "fixed"
        elif v.dist == "choice":
            value = v.values[int(rng.integers(len(v.values)))]
            if v.key == "turbulence.kind" and value in TURBULENCE_SEVERITY:
                out["turbulence.severity"] = TURBULENCE_SEVERITY[value]
                value = "milspec"
        elif v.dist == "horizontal_direction":
            az = float(rng.uniform(0.0, 2 * math.pi))
            value = [math.cos(az), math.sin(az), 0.0]
        else:
            section, _, key = v.key.partition(".")
            current = np.array(getattr(getattr(base, section), key), float)
            value = _flatten((current + rng.normal(0.0, v.sigma, current.shape)).tolist())
        out[v.key] = value
    out["simulation.seed"] = int(rng.integers(2**31 - 1))
    return out


def run_one(spec: Spec, k: int, plant: str) -> dict[str, Any]:
    """One run as a row: sampled inputs, seed, plant, status, failure, metrics."""
    from importlib.metadata import version

    from validation.loop import metrics

    start = time.perf_counter()
    row: dict[str, Any] = {
        "sample": k,
        "plant": "ideal" if plant == "ideal" else "jsbsim",
        "aircraft": "" if plant == "ideal" else plant,
        "wingman_version": version("wingman"),
    }
    try:
        overrides = sample_overrides(spec, k)
        row["seed"] = overrides["simulation.seed"]
        row["inputs"] = repr(sorted(overrides.items()))
        base = load_scenario(spec.base, spec.overrides)
        for v in spec.vary:
            val = overrides[v.key]
            if v.dist == "normal_perturbation":  # the input is the RMS perturbation (m)
                section, _, key = v.key.partition(".")
                ref = np.array(getattr(getattr(base, section), key), float)
                val = float(np.sqrt(np.mean((np.array(val) - ref) ** 2)))
            elif v.dist == "horizontal_direction":  # the input is the azimuth (deg)
                val = float(np.degrees(np.arctan2(val[1], val[0])))
            elif isinstance(val, list):  # per-link delays: the largest extra delay
                val = float(np.max(val))
            row[f"in.{v.key}"] = val
        s = load_scenario(spec.base, overrides)
        if plant == "ideal":
            from validation.loop.simulate import simulate

            run, fid = simulate(s)[0], {}
        else:
            from aircraft.adapter import jsbsim_version
            from validation.loop.flight import fidelity, fly
            from validation.loop.scenario import load_aircraft

            run, ideal = fly(s, load_aircraft(plant))
            fid = fidelity(run, ideal)
            row["jsbsim_version"] = jsbsim_version()
        m = metrics.summary(run)
        row.update({f"iae_{a}": m["iae"][a] for a in "xyz"})
        row.update({f"itae_{a}": m["itae"][a] for a in "xyz"})
        row.update({k2: m[k2] for k2 in ("final_error_m", "max_error_m", "settling_time_s")})
        row.update(fid)
        row["status"] = "failed" if run.failure else "ok"
        row["failure_reason"] = run.failure["reason"] if run.failure else ""
        row["held"] = run.failure is None and m["final_error_m"] <= HELD_M
    except Exception as exc:  # a run that raises is a row, and the batch goes on
        row.update(
            {
                "status": "error",
                "failure_reason": f"{type(exc).__name__}: {exc}",
                "held": False,
                "traceback": traceback.format_exc(limit=3),
            }
        )
    row["run_time_s"] = time.perf_counter() - start
    return row


def run_chunk(spec: Spec, pairs: list[tuple[int, str]]) -> list[dict[str, Any]]:
    """A task: several runs in one worker (FDMs are built in the worker, never pickled)."""
    return [run_one(spec, k, p) for k, p in pairs]


def done_pairs(out: Path) -> set[tuple[int, str]]:
    """(sample, plant) pairs already stored in ``out`` (only complete parts count)."""
    import pyarrow.parquet as pq

    done = set()
    for part in sorted(out.glob("part-*.parquet")):
        t = pq.read_table(part, columns=["sample", "plant", "aircraft"]).to_pylist()
        done |= {(r["sample"], r["aircraft"] or r["plant"]) for r in t}
    return done


def write_part(out: Path, rows: list[dict], index: int) -> Path:
    """Write one chunk's rows as a parquet part, atomically."""
    import pandas as pd

    path = out / f"part-{index:06d}-{os.getpid()}.parquet"
    tmp = path.with_suffix(".tmp")
    pd.DataFrame(rows).to_parquet(tmp, index=False)
    os.replace(tmp, path)
    return path


def read_results(out: Path):
    """All stored rows as one pandas DataFrame, sorted by sample and plant."""
    import pandas as pd

    parts = sorted(out.glob("part-*.parquet"))
    if not parts:
        return pd.DataFrame()
    df = pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
    return df.sort_values(["sample", "plant", "aircraft"]).reset_index(drop=True)


def lost_rows(pairs: list[tuple[int, str]], exc: BaseException) -> list[dict[str, Any]]:
    """Rows for runs whose worker was lost twice: failed, with the reason."""
    return [
        {
            "sample": k,
            "plant": "ideal" if p == "ideal" else "jsbsim",
            "aircraft": "" if p == "ideal" else p,
            "status": "error",
            "failure_reason": f"worker lost: {type(exc).__name__}: {exc}",
            "held": False,
        }
        for k, p in pairs
    ]


def run_batch(
    spec: Spec,
    out: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
) -> Path:
    """Run (or resume) a batch into ``out``; returns the folder."""
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    if any(out.glob("part-*.parquet")) and not resume:
        raise ScenarioError(f"{out} already holds results: use --resume, or another --out")
    for tmp in out.glob("*.tmp"):  # half-written parts of a killed batch never count
        tmp.unlink()
    done = done_pairs(out)
    todo = [(k, p) for k in range(spec.n) for p in spec.plants if (k, p) not in done]
    chunks = [todo[i : i + CHUNK] for i in range(0, len(todo), CHUNK)]
    start = len(list(out.glob("part-*.parquet")))
    bar = tqdm(total=len(todo), disable=not progress, unit="run", file=None)
    failures = 0

    def record(i: int, rows: list[dict]) -> None:
        nonlocal failures
        write_part(out, rows, start + i)
        failures += sum(not r.get("held", False) for r in rows)
        bar.update(len(rows))
        bar.set_postfix(not_held=failures)

    if scheduler:
        from distributed import Client, as_completed

        with Client(scheduler) as client:
            futures = {
                client.submit(run_chunk, spec, c, retries=1, pure=False): i
                for i, c in enumerate(chunks)
            }
            for fut in as_completed(futures):
                i = futures[fut]
                try:
                    rows = fut.result()
                except Exception as exc:  # a lost worker, twice: the runs are failed rows
                    rows = lost_rows(chunks[i], exc)
                record(i, rows)
    else:
        from concurrent.futures import as_completed

        from validation.studies.workers import process_pool

        pending = dict(enumerate(chunks))
        for attempt in range(2):  # a crashed worker process breaks the pool: retry once
            with process_pool(workers or os.cpu_count()) as pool:
                futures = {pool.submit(run_chunk, spec, c): i for i, c in pending.items()}
                for fut in as_completed(futures):
                    i = futures[fut]
                    try:
                        rows = fut.result()
                    except Exception as exc:
                        if attempt == 0:
                            continue
                        rows = lost_rows(pending[i], exc)
                    record(i, rows)
                    del pending[i]
            if not pending:
                break
    bar.close()
    return out


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)
