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

import dataclasses
import hashlib
import json
import math
import os
import re
import sys
import time
import traceback
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from wingman.validation.loop.flight import parse_plant, plant_key
from wingman.validation.loop.guest import LawTimeout
from wingman.validation.loop.scenario import (
    ScenarioError,
    builtin_aircraft,
    is_path,
    load_scenario,
    read_file_bytes,
    read_toml,
    typed,
)
from wingman.validation.output import dumps, printable
from wingman.validation.progress import Progress, info
from wingman.validation.studies.workers import Interrupted, deferred_interrupts, runner

from wingman.folders import OutputFolder

CHUNK = 4  # rows per part: few files, and a killed (SIGKILL) batch loses at most this many
GRID_KEYS = ("delay.tau_s", "network.broadcast_period_s", "network.jitter_s", "network.timeout_s")
DISTRIBUTIONS = ("uniform", "choice", "normal_perturbation", "horizontal_direction")
# MIL-F-8785C's intensities as JSBSim reads them: the severity 2000 ft and more above ground,
# the wind at 20 ft (15, 30, 45 kt) below 1000 ft
TURBULENCE_SEVERITY = {"light": 3, "moderate": 4, "severe": 6}
TURBULENCE_WIND_20FT_MPS = {"light": 7.7, "moderate": 15.4, "severe": 23.2}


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
    text: str = ""  # the spec file's full text, stored with the batch

    @property
    def sha256(self) -> str:
        """Hash of the spec's text (what ``--resume`` compares)."""
        return hashlib.sha256(self.text.encode()).hexdigest()


MAX_SAMPLES = 1_000_000  # samples of one batch
VARY_FIELDS = {
    "uniform": {"low", "high"},
    "choice": {"values"},
    "normal_perturbation": {"sigma"},
    "horizontal_direction": set(),
}


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _vary(v: Any, where: str) -> Vary:
    """One ``[[vary]]`` table, typed and checked (its values are tried on the base scenario)."""
    if not isinstance(v, dict):
        raise ScenarioError(f"{where}: must be a table with key and dist, got {v!r}")
    dist, key = v.get("dist"), v.get("key")
    if dist not in DISTRIBUTIONS:
        raise ScenarioError(
            f"{where}: unknown distribution {dist!r} (one of {', '.join(DISTRIBUTIONS)})"
        )
    if not isinstance(key, str):
        raise ScenarioError(f"{where}: needs key (a scenario key such as delay.tau_s)")
    unknown = set(v) - {"key", "dist"} - VARY_FIELDS[dist]
    missing = VARY_FIELDS[dist] - set(v)
    if unknown or missing:
        raise ScenarioError(
            f"{where}: {dist} takes {sorted(VARY_FIELDS[dist]) or 'no parameters'}"
            f"{f'; unknown: {sorted(unknown)}' if unknown else ''}"
            f"{f'; missing: {sorted(missing)}' if missing else ''}"
        )
    low = high = sigma = 0.0
    values: tuple = ()
    if dist == "uniform":
        low, high = _number(v["low"], f"{where}: low"), _number(v["high"], f"{where}: high")
        if not low < high:
            raise ScenarioError(f"{where}: uniform needs low < high, got {low} and {high}")
    elif dist == "choice":
        if not isinstance(v["values"], list) or not v["values"]:
            raise ScenarioError(f"{where}: choice needs a non-empty list of values")
        values = tuple(v["values"])
    elif dist == "normal_perturbation":
        sigma = _number(v["sigma"], f"{where}: sigma")
        if sigma < 0:
            raise ScenarioError(f"{where}: normal_perturbation needs sigma >= 0, got {sigma}")
    return Vary(key, dist, low, high, values, sigma)


def spec_text(name_or_path: str) -> str:
    """The full text of a spec file (built-in or a path), as stored with its batch."""
    folder = resources.files("wingman.validation") / "montecarlo"
    if is_path(name_or_path):
        return read_file_bytes(Path(name_or_path), "Monte Carlo spec").decode("utf-8", "replace")
    return (folder / f"{name_or_path}.toml").read_text()


def load_spec(name_or_path: str, n: int | None = None) -> Spec:
    """Load and check a spec; ``n`` overrides its sample count.

    Every field is typed and every distribution is tried on the base scenario at its extremes
    (each choice value, both ends of a uniform range), so a bad spec fails here, before any run.
    """
    folder = resources.files("wingman.validation") / "montecarlo"
    t, where = read_toml(name_or_path, folder, "Monte Carlo spec")
    known = {"name", "base", "plants", "n", "seed", "vary", "set"}
    if set(t) - known:
        raise ScenarioError(f"{where}: unknown key(s) {sorted(set(t) - known)}")
    count = t.get("n", 100) if n is None else n
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_SAMPLES:
        raise ScenarioError(
            f"{where}: n must be a positive integer (at most {MAX_SAMPLES}), got {count!r}"
        )
    seed = t.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise ScenarioError(f"{where}: seed must be a non-negative integer, got {seed!r}")
    for key in ("name", "base"):
        if key in t and (not isinstance(t[key], str) or not t[key]):
            raise ScenarioError(f"{where}: {key} must be a non-empty string, got {t[key]!r}")
    plants = t.get("plants", ["ideal"])
    if not isinstance(plants, list) or not plants or not all(isinstance(p, str) for p in plants):
        raise ScenarioError(f"{where}: plants must be a non-empty list of names, got {plants!r}")
    if len(set(plants)) != len(plants):
        raise ScenarioError(f"{where}: plants lists a plant twice: {plants}")
    for p in plants:
        _, name = parse_plant(p)
        if name is not None and name not in builtin_aircraft():
            raise ScenarioError(
                f"{where}: unknown plant {p!r} (ideal, an aircraft: "
                f"{', '.join(builtin_aircraft())}, or pointmass:NAME)"
            )
    raw_vary = t.get("vary", [])
    if not isinstance(raw_vary, list):
        raise ScenarioError(f"{where}: vary must be an array of tables ([[vary]])")
    vary = [_vary(v, f"{where}: vary[{i}]") for i, v in enumerate(raw_vary)]
    keys = [v.key for v in vary]
    if len(set(keys)) != len(keys):
        raise ScenarioError(f"{where}: vary names a key twice: {keys}")
    fixed = t.get("set", {})
    if not isinstance(fixed, dict):
        raise ScenarioError(f"{where}: set must be a table of scenario keys")
    base = t.get("base", "paper")
    if is_path(base) and is_path(name_or_path) and not Path(base).is_absolute():
        base = str(Path(name_or_path).parent / base)  # as a scenario's base: from its folder
    spec = Spec(
        t.get("name", Path(where).stem),
        base,
        tuple(plants),
        count,
        seed,
        tuple(vary),
        dict(fixed),
        spec_text(name_or_path),
    )
    for key in [v.key for v in vary] + list(spec.overrides):
        if not _known_key(key):
            raise ScenarioError(f"{where}: {key} is not a scenario key")
    try:
        load_scenario(spec.base)
    except ScenarioError as exc:
        raise ScenarioError(f"{where}: base = {spec.base!r}: {exc}") from None
    try:
        base = load_scenario(spec.base, spec.overrides)
        for v in vary:  # the extremes of every distribution must make a valid scenario
            for value in _extremes(v, base):
                load_scenario(spec.base, {**spec.overrides, **_value_overrides(v, value)})
        sample_overrides(spec, 0)
        if any(p != "ideal" for p in plants):
            from wingman.validation.loop.flight import check_flyable
            from wingman.validation.loop.scenario import load_aircraft

            for p in (p for p in plants if p != "ideal"):
                kind, name = parse_plant(p)
                check_flyable(base, load_aircraft(name), kind)
    except ScenarioError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    return spec


def _turbulence_level(overrides: dict[str, Any], values: tuple) -> str:
    """The named level (``light``, ...) whose severity and 20-ft wind ``overrides`` set, if any."""
    drawn = (overrides.get("turbulence.severity"), overrides.get("turbulence.wind_20ft_mps"))
    for name in values:
        if drawn == (TURBULENCE_SEVERITY.get(name), TURBULENCE_WIND_20FT_MPS.get(name)):
            return name
    return "milspec"


def _value_overrides(v: Vary, value: Any) -> dict[str, Any]:
    """The scenario overrides that one drawn value means.

    A drawn delay is a fixed one; a named turbulence level is the MIL-spec model at its severity
    and its wind at 20 ft.
    """
    if v.key == "delay.tau_s":
        return {"delay.kind": "fixed", v.key: value}
    if v.key == "turbulence.kind" and value in TURBULENCE_SEVERITY:
        return {
            "turbulence.severity": TURBULENCE_SEVERITY[value],
            "turbulence.wind_20ft_mps": TURBULENCE_WIND_20FT_MPS[value],
            v.key: "milspec",
        }
    return {v.key: value}


def _numeric(base, dotted: str) -> np.ndarray:
    """The base scenario's value of a key as a float array (for normal_perturbation)."""
    section, _, key = dotted.partition(".")
    try:
        return np.array(getattr(getattr(base, section), key), float)
    except (TypeError, ValueError):
        raise ScenarioError(f"normal_perturbation needs a numeric key, {dotted} is not") from None


def _extremes(v: Vary, base) -> list[Any]:
    """Values a distribution can take at its ends (choice: every value)."""
    if v.dist == "choice":
        return list(v.values)
    if v.dist == "normal_perturbation":  # the base value and a 6-sigma draw either way
        value = _numeric(base, v.key)
        return [(value + sign * 6 * v.sigma).tolist() for sign in (-1, 1)]
    if v.dist == "horizontal_direction":
        return [[1.0, 0.0, 0.0]]
    if v.dist == "uniform":
        rate = base.simulation.rate_hz
        if v.key == "delay.link_extra_s":
            n = base.n_followers
            return [[[round(x * rate) / rate] * n for _ in range(n)] for x in (v.low, v.high)]
        if v.key in GRID_KEYS:
            return [round(x * rate) / rate for x in (v.low, v.high)]
        return [v.low, v.high]
    return []


def _known_key(dotted: str) -> bool:
    """Whether ``section.key`` names a field of the scenario (values are checked per run)."""
    import dataclasses
    import typing

    from wingman.validation.loop.formations import FORMATION_KEYS
    from wingman.validation.loop.scenario import Scenario

    section, _, key = dotted.partition(".")
    generated = {("formation", k) for k in FORMATION_KEYS} | {
        ("topology", "graph"),
        ("topology", "k"),
        ("controller", "gain"),
    }
    if (section, key) in generated:
        return True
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
    rate = base.simulation.rate_hz
    for v in spec.vary:
        if v.dist == "uniform" and v.key == "delay.link_extra_s":
            # per-link extra delays: one draw per follower link, on the control grid
            n = base.n_followers
            draws = np.round(rng.uniform(v.low, v.high, (n, n)) * rate) / rate
            np.fill_diagonal(draws, 0.0)
            value = draws.tolist()
        elif v.dist == "uniform":
            value = float(rng.uniform(v.low, v.high))
            if v.key in GRID_KEYS:  # delays and message periods lie on the control grid
                value = round(value * rate) / rate
        elif v.dist == "choice":
            value = v.values[int(rng.integers(len(v.values)))]
        elif v.dist == "horizontal_direction":
            az = float(rng.uniform(0.0, 2 * math.pi))
            value = [math.cos(az), math.sin(az), 0.0]
        else:
            current = _numeric(base, v.key)
            value = _flatten((current + rng.normal(0.0, v.sigma, current.shape)).tolist())
        out.update(_value_overrides(v, value))
    out["simulation.seed"] = int(rng.integers(2**31 - 1))
    return out


def run_one(spec: Spec, k: int, plant: str) -> dict[str, Any]:
    """One run as a row: sampled inputs, seed, plant, status, failure, metrics."""
    from importlib.metadata import version

    from wingman.validation.loop import metrics

    start = time.perf_counter()
    kind, aircraft = parse_plant(plant)
    row: dict[str, Any] = {
        "sample": k,
        "plant": kind,
        "aircraft": aircraft or "",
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
            elif v.key == "turbulence.kind" and val == "milspec":  # the level drawn, by name
                val = _turbulence_level(overrides, v.values)
            row[f"in.{v.key}"] = val
        s = load_scenario(spec.base, overrides)
        if plant == "ideal":
            from wingman.validation.loop.simulate import simulate

            run, fid = simulate(s)[0], {}
        else:
            from wingman.aircraft.adapter import jsbsim_version
            from wingman.validation.loop.flight import fidelity, fly
            from wingman.validation.loop.scenario import load_aircraft

            run, ideal = fly(s, load_aircraft(aircraft), plant=kind)
            fid = fidelity(run, ideal)
            row["jsbsim_version"] = jsbsim_version()
        m = metrics.summary(run)
        row.update({f"iae_{a}": m["iae"][a] for a in "xyz"})
        row.update({f"itae_{a}": m["itae"][a] for a in "xyz"})
        row.update({k2: m[k2] for k2 in ("final_error_m", "max_error_m", "settling_time_s")})
        row.update(fid)
        safe = metrics.safety(run, s.build_topology().hops(), s.safety)
        row["min_separation_m"] = safe["min_separation"]["min_separation_m"]
        row["wake_time_s"] = safe["wake"]["total_s"]
        row["status"] = "failed" if run.failure else "ok"
        row["failure_reason"] = run.failure["reason"] if run.failure else ""
        v = run.verdict.as_dict()
        lo, hi = v["growth_rate_ci_per_s"] or (None, None)
        row.update(
            held=v["held"],
            verdict=v["verdict"],
            growth_rate_per_s=v["growth_rate_per_s"],
            growth_rate_lo_per_s=lo,
            growth_rate_hi_per_s=hi,
            residual_max_m=v["residual_max_m"],
            residual_rms_m=v["residual_rms_m"],
            end_time_s=v["end_time_s"],
            within_tolerance_from_s=v["within_tolerance_from_s"],
        )
    except LawTimeout as exc:  # a law that hangs fails its run, and the batch goes on
        row.update(
            {
                "status": "failed",
                "failure_reason": "law_timeout",
                "failure_detail": str(exc),
                "held": False,
                "verdict": "failed",
            }
        )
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


PART = re.compile(r"part-(\d{6,})-(\d+)\.parquet")  # part-INDEX-PID.parquet: Wingman's names


def _parts(out: Path) -> list[Path]:
    """The files of ``out`` named as Wingman names its parts (any other file is not one)."""
    return sorted(p for p in out.glob("part-*.parquet") if PART.fullmatch(p.name) and p.is_file())


def _readable_parts(out: Path) -> list[Path]:
    """The complete parts of ``out``; a part that cannot be read is named and set aside.

    Its runs are then missing from the batch, so ``--resume`` recomputes them.
    """
    import pyarrow.parquet as pq

    good = []
    for part in _parts(out):
        try:
            names = set(pq.read_schema(part).names)
            if not {"sample", "plant", "aircraft"} <= names:
                raise ValueError("not a part of a Wingman batch (no sample, plant, aircraft)")
            good.append(part)
        except Exception as exc:  # any unreadable file: pyarrow raises several types
            part.replace(part.with_suffix(".corrupt"))
            print(
                f"wingman: {part.name} is corrupt ({type(exc).__name__}: {exc}): set aside as "
                f"{part.with_suffix('.corrupt').name}; its runs are recomputed",
                file=sys.stderr,
            )
    return good


def done_pairs(out: Path) -> set[tuple[int, str]]:
    """(sample, plant) pairs already stored in ``out`` (only complete, readable parts count)."""
    import pyarrow.parquet as pq

    done = set()
    for part in _readable_parts(out):
        t = pq.read_table(part, columns=["sample", "plant", "aircraft"]).to_pylist()
        done |= {(r["sample"], plant_key(r["plant"], r["aircraft"])) for r in t}
    return done


def write_part(out: OutputFolder, rows: list[dict], index: int) -> Path:
    """Write one part's rows as a parquet file, atomically (under a temporary of its own)."""
    import io

    import pandas as pd

    buf = io.BytesIO()
    pd.DataFrame(rows).to_parquet(buf, index=False)
    return out.write_bytes(f"part-{index:06d}-{os.getpid()}.parquet", buf.getvalue())


class PartStore:
    """The batch's parts as the runner's store: each run's row kept once, CHUNK rows a part.

    Rows are unique by construction: this is the folder's one writer (it holds the lock), it
    knows every stored (sample, plant) pair, and a pair already stored is never written again.
    A part is written as soon as it holds CHUNK rows, and whatever is left when the batch ends
    or is interrupted.
    """

    def __init__(self, out: OutputFolder, done: set[tuple[int, str]]) -> None:
        self.out, self.done = out, done
        self.index = max((int(PART.fullmatch(p.name)[1]) for p in _parts(out.root)), default=-1)
        self.stored = 0
        self._rows: list[dict] = []

    def get(self, key: tuple[int, str]) -> tuple[bool, Any]:
        """Stored pairs are never submitted (the batch leaves them out): nothing to take."""
        return False, None

    def put(self, task) -> None:
        """Keep a finished run's row (a run whose worker was lost twice: a failed row)."""
        if task.key in self.done:
            return
        row = task.value if task.error is None else lost_rows([task.key], task.error)[0]
        self.done.add(task.key)
        self._rows.append(row)
        if len(self._rows) >= CHUNK:
            self.flush()

    def flush(self) -> None:
        """Write the rows held as one part (a signal waits until the part is whole)."""
        if not self._rows:
            return
        with deferred_interrupts():
            self.index += 1
            write_part(self.out, self._rows, self.index)
            self.stored += len(self._rows)
            self._rows = []


def read_results(out: Path):
    """All stored rows as one pandas DataFrame, sorted by sample and plant, one row per run."""
    import pandas as pd

    parts = _readable_parts(out)
    if not parts:
        return pd.DataFrame()
    df = pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
    df = df.drop_duplicates(["sample", "plant", "aircraft"], keep="first")
    return df.sort_values(["sample", "plant", "aircraft"]).reset_index(drop=True)


MANIFEST = "manifest.json"


@dataclass(frozen=True)
class Manifest:
    """What ``manifest.json`` holds (:func:`manifest`), typed when it is read back."""

    spec: str
    spec_sha256: str
    base_scenario_sha256: str
    n: int
    wingman_version: str
    spec_text: str


def manifest(spec: Spec) -> dict[str, Any]:
    """What identifies a batch: the spec (text and hash), its base scenario, N, the version."""
    from importlib.metadata import version

    base = load_scenario(spec.base, spec.overrides)
    return {
        "spec": spec.name,
        "spec_sha256": spec.sha256,
        "base_scenario_sha256": hashlib.sha256(repr(base).encode()).hexdigest(),
        "n": spec.n,
        "wingman_version": version("wingman"),
        "spec_text": spec.text,
    }


def check_resume(out: Path, spec: Spec, resume: bool) -> str | None:
    """Refuse to mix runs of another spec, N or version into ``out``; returns a note or None.

    Raises
    ------
    ScenarioError
        If ``out`` holds runs and ``resume`` is off, or they come from another spec, base
        scenario or Wingman version, or from a larger N (a larger N extends the batch).
    """
    if not _parts(out):
        return None
    if not resume:
        raise ScenarioError(f"{out} already holds results: use --resume, or another --out")
    path = out / MANIFEST
    try:
        stored = json.loads(path.read_text())
    except OSError:
        raise ScenarioError(
            f"{out} holds runs but no {MANIFEST}: cannot tell which spec made them; "
            "use another --out"
        ) from None
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise ScenarioError(f"{path}: corrupt (not JSON); use another --out") from None
    stored = dataclasses.asdict(typed(Manifest, stored, str(path)))
    if stored["n"] < 1:
        raise ScenarioError(f"{path}: n must be a positive integer, got {stored['n']}")
    now = manifest(spec)
    differs = [
        what
        for key, what in (
            (
                "spec_sha256",
                f"the spec text (stored {str(stored.get('spec_sha256'))[:12]}, "
                f"now {now['spec_sha256'][:12]})",
            ),
            ("base_scenario_sha256", f"the base scenario {spec.base!r}"),
            (
                "wingman_version",
                f"the Wingman version (stored {stored.get('wingman_version')}, "
                f"now {now['wingman_version']})",
            ),
        )
        if stored.get(key) != now[key]
    ]
    if differs:
        raise ScenarioError(
            f"--resume {out}: {'; '.join(differs)} differ from the stored batch's; "
            "use another --out"
        )
    if spec.n < stored["n"]:
        raise ScenarioError(
            f"--resume {out}: --n {spec.n} is smaller than the stored batch's n = "
            f"{stored.get('n')}; give --n {stored.get('n')} or more"
        )
    if spec.n > stored["n"]:
        return f"extending the batch from {stored['n']} to {spec.n} samples"
    return None


def lost_rows(pairs: list[tuple[int, str]], exc: BaseException) -> list[dict[str, Any]]:
    """Rows for runs whose worker was lost twice: failed, with the reason."""
    return [
        {
            "sample": k,
            "plant": parse_plant(p)[0],
            "aircraft": parse_plant(p)[1] or "",
            "status": "error",
            "failure_reason": f"worker lost: {type(exc).__name__}: {exc}",
            "held": False,
        }
        for k, p in pairs
    ]


def run_batch(
    spec: Spec,
    out: OutputFolder | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
) -> Path:
    """Run (or resume) a batch into ``out``; returns the folder.

    Runs go one per task to the runner (:func:`workers.runner`), a few per worker in flight,
    and each finished run is kept in a part (:class:`PartStore`). On SIGINT or SIGTERM
    (:class:`workers.Interrupted`) every finished run is stored before the interrupt goes on,
    with what was kept said on it.
    """
    folder = out if isinstance(out, OutputFolder) else OutputFolder(out)
    root = folder.root
    note = check_resume(root, spec, resume)
    store = PartStore(folder, done_pairs(root))
    todo = [(k, p) for k in range(spec.n) for p in spec.plants if (k, p) not in store.done]
    total = spec.n * len(spec.plants)
    not_held = 0
    try:
        # the workers first: a scheduler that does not answer leaves the folder as it was
        with runner(workers, scheduler, store) as pool:
            if progress:
                where = scheduler or f"{workers or os.cpu_count()} local processes"
                header = f"{spec.name}: {spec.n} samples x {len(spec.plants)} plants on {where}"
                info(f"{printable(header)} -> {root}")
            if note:
                info(f"wingman: {note}")
            folder.write_text(MANIFEST, dumps(manifest(spec), indent=2))
            with Progress(len(todo), "run", shown=progress) as bar:
                for task in pool.imap(run_one, [(spec, k, p) for k, p in todo], todo):
                    held = task.error is None and task.value.get("held", False)
                    not_held += not held
                    sample, plant = todo[task.index]
                    bar.step(
                        f"sample {sample} on {printable(plant)}: "
                        f"{'held' if held else 'not held'} ({not_held} not held so far)"
                    )
    except Interrupted as exc:
        exc.kept = f"{len(store.done)} of {total} runs stored in {root}"
        raise
    return root


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default), inside [0, 1].

    scipy's ``binomtest(...).proportion_ci(method="wilson")``; ``(0, 1)`` for no trials.
    """
    from scipy.stats import binomtest

    if n == 0:
        return 0.0, 1.0
    ci = binomtest(successes, n).proportion_ci(confidence, method="wilson")
    p = successes / n  # round-off at 0 % and 100 % (a lower end of 2.8e-17): clamp to k / n
    return min(float(ci.low), p), max(float(ci.high), p)


def held_table(df):
    """How often the formation holds, per plant, as a pandas DataFrame.

    Runs, runs not held, P(not held) with its Wilson 95 % interval, and the runs that left the
    envelope or raised.
    """
    import pandas as pd

    rows = []
    if len(df):
        for (plant, ac), g in df.groupby(["plant", "aircraft"]):
            fails = int((~g["held"].astype(bool)).sum())
            lo, hi = wilson_interval(fails, len(g))
            rows.append(
                {
                    "plant": plant,
                    "aircraft": ac,
                    "runs": len(g),
                    "not_held": fails,
                    "p_not_held": fails / len(g),
                    "wilson_lo": lo,
                    "wilson_hi": hi,
                    "failed": int((g["status"] != "ok").sum()),
                }
            )
    return pd.DataFrame(
        rows,
        columns=[
            "plant",
            "aircraft",
            "runs",
            "not_held",
            "p_not_held",
            "wilson_lo",
            "wilson_hi",
            "failed",
        ],
    )
