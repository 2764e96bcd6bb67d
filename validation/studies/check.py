"""``wingman check``: regression bounds and stored baselines for the quick set.

A bounds file (``validation/bounds.toml`` by default) lists, per case (scenario, plant and
aircraft), upper or lower bounds on metrics, each with its rationale, and the per-plant
tolerance of the stored baselines: compact reference time series (the position errors of every
follower, sampled at ``baseline.rate_hz``) in ``validation/baselines/``, compared sample by
sample. Runs are deterministic, which is what allows tight bounds. A missing baseline fails.

A run with ``--set`` overrides (a user's law is one: ``controller.law``) or an
``--aircraft-file`` has baselines of its own: their names carry a key, the first 10 hex digits
of the SHA-256 of the overrides and of the aircraft file's bytes (:func:`baseline_key`), so a
user's law is never compared with the paper's series. ``--baselines DIR`` reads them from, and
``--write-baseline`` writes them to, a folder of the user's; the shipped ones are read only.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from wingman.validation.loop import metrics
from wingman.validation.loop.scenario import (
    ScenarioError,
    decode_toml,
    load_aircraft,
    load_scenario,
    read_file_bytes,
    typed,
)
from wingman.validation.loop.simulate import Run, simulate
from wingman.validation.output import dumps, safe_name
from wingman.validation.studies.certify import stability_result

from wingman.folders import OutputFolder

DEFAULT_BOUNDS = Path(__file__).parents[1] / "bounds.toml"
BASELINES = Path(__file__).parents[1] / "baselines"
LATE_FRACTION = 0.25  # late_max_error_m: the last quarter of the horizon
OBSERVED_MARGIN = "observed_delay_margin_s"
MARGIN_PREFIX = "margin."  # margin.gust:tail, margin.initial-error, ...: the largest value held
CERTIFIED = ("exact_delay_margin_s", "lmi_max_tau_s")


@dataclass(frozen=True)
class Bound:
    """One bound: ``min <= metric <= max`` for a case, and why.

    ``aircraft`` names the airframe of a plant that flies one (``jsbsim``, ``pointmass``).
    """

    scenario: str
    plant: str
    metric: str
    why: str
    aircraft: str = ""
    max: float | None = None
    min: float | None = None

    @property
    def case(self) -> tuple[str, str, str]:
        """``(scenario, plant, aircraft)``."""
        return self.scenario, self.plant, self.aircraft


RUN_METRICS = (
    *(f"{k}.{a}" for k in ("iae", "itae") for a in "xyz"),
    "final_error_m",
    "max_error_m",
    "settling_time_s",
    "late_max_error_m",
    "status_ok",
    "held",
    "min_separation_m",
    OBSERVED_MARGIN,
)
PLANT_METRICS = {
    "ideal": (*RUN_METRICS, *CERTIFIED),
    "jsbsim": (
        *RUN_METRICS,
        "accel_tracking_rms_mps2",
        "clipping_rms_mps2",
        "inner_loop_tracking_rms_mps2",
        "max_deviation_m",
        "saturation_fraction",
    ),
}
PLANT_METRICS["pointmass"] = PLANT_METRICS["jsbsim"]


def _finite(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)


def _bound(row: Any, where: str) -> Bound:
    """One ``[[bound]]`` table, typed and checked against the known scenarios and metrics."""
    b = typed(Bound, row, where)
    for key in ("scenario", "plant", "metric", "why"):
        if not getattr(b, key).strip():
            raise ScenarioError(f"{where}: {key} must be a non-empty string")
    if b.plant not in PLANT_METRICS:
        raise ScenarioError(
            f"{where}: plant must be one of {', '.join(PLANT_METRICS)}, got {b.plant!r}"
        )
    if b.plant == "ideal" and b.aircraft:
        raise ScenarioError(f"{where}: an ideal bound flies no aircraft, got {b.aircraft!r}")
    if b.plant != "ideal":
        if not b.aircraft.strip():
            raise ScenarioError(f"{where}: a {b.plant} bound needs aircraft")
        try:
            load_aircraft(b.aircraft)
        except ScenarioError as exc:
            raise ScenarioError(f"{where}: aircraft: {exc}") from None
    try:
        scenario = load_scenario(b.scenario)
    except ScenarioError as exc:
        raise ScenarioError(f"{where}: scenario: {exc}") from None
    if b.metric.startswith(MARGIN_PREFIX):
        from wingman.validation.studies.margins import parse_axes

        label = b.metric.removeprefix(MARGIN_PREFIX)
        try:
            parse_axes([label], scenario, 1.0)
        except ScenarioError as exc:
            problem = str(exc).removeprefix(f"--axis {label}: ")
            raise ScenarioError(f"{where}: metric {b.metric!r}: {problem}") from None
    elif b.metric not in PLANT_METRICS[b.plant]:
        raise ScenarioError(
            f"{where}: unknown metric {b.metric!r} for plant {b.plant} "
            f"(known: {', '.join(PLANT_METRICS[b.plant])})"
        )
    if b.max is None and b.min is None:
        raise ScenarioError(f"{where}: needs a max or a min")
    if b.max is not None and b.min is not None and b.min > b.max:
        raise ScenarioError(f"{where}: min {b.min} exceeds max {b.max}")
    return b


@dataclass(frozen=True)
class BaselineSpec:
    """The ``[baseline]`` table: sample rate of the stored series and the tolerances (m).

    ``tolerance_m`` per plant (``ideal`` and ``jsbsim`` required, ``pointmass`` optional);
    ``channel_tolerance_m`` per plant, a tolerance per channel-name prefix.
    """

    rate_hz: int
    tolerance_m: dict[str, float]
    channel_tolerance_m: dict[str, dict[str, float]] = field(default_factory=dict)


def _baseline_table(table: Any, where: str) -> dict[str, Any]:
    """The ``[baseline]`` table, typed: sample rate and the per-plant tolerances, all present."""
    b = typed(BaselineSpec, table, where, "baseline")
    if not 1 <= b.rate_hz <= 1000:
        raise ScenarioError(f"{where}: baseline.rate_hz must be an integer in [1, 1000]")
    if not {"ideal", "jsbsim"} <= set(b.tolerance_m) <= set(PLANT_METRICS):
        raise ScenarioError(
            f"{where}: baseline.tolerance_m needs ideal and jsbsim (and may give pointmass)"
        )
    if not set(b.channel_tolerance_m) <= set(PLANT_METRICS):
        raise ScenarioError(
            f"{where}: baseline.channel_tolerance_m: tables per plant "
            f"({', '.join(PLANT_METRICS)}), got {sorted(b.channel_tolerance_m)}"
        )
    values = [
        *b.tolerance_m.values(),
        *(v for t in b.channel_tolerance_m.values() for v in t.values()),
    ]
    if not all(v >= 0 for v in values):
        raise ScenarioError(f"{where}: baseline tolerances must be finite numbers >= 0 (m)")
    return dataclasses.asdict(b)


def load_bounds(path: Path) -> tuple[list[Bound], dict[str, Any]]:
    """Read and check a bounds file; returns the bounds and its ``[baseline]`` table.

    Raises
    ------
    ScenarioError
        On an unreadable or malformed file, an unknown key, scenario, aircraft or metric, a
        bound that is not a finite number, missing tolerances, or a file that bounds nothing.
    """
    table = decode_toml(read_file_bytes(path, "bounds"), str(path), "bounds")
    rows = table.get("bound", [])
    if set(table) - {"bound", "baseline"} or not isinstance(rows, list):
        raise ScenarioError(f"{path}: only [[bound]] and [baseline] tables are allowed")
    bounds = [_bound(row, f"{path}: bound[{i}]") for i, row in enumerate(rows)]
    if not bounds:
        raise ScenarioError(f"{path}: no [[bound]]: a check of nothing cannot pass")
    default = {"rate_hz": 2, "tolerance_m": {"ideal": 1e-6, "jsbsim": 0.5}}
    baseline = _baseline_table(table.get("baseline", default), str(path))
    return bounds, baseline


def read_baseline(path: Path) -> dict[str, list[float]]:
    """A stored baseline: ``t_s`` and channels of equal length, all numbers; else exit 2."""
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScenarioError(f"{path}: corrupt baseline ({type(exc).__name__})") from None
    ok = isinstance(data, dict) and isinstance(data.get("t_s"), list)
    ok = ok and all(
        isinstance(v, list) and len(v) == len(data["t_s"]) and all(map(_finite, v))
        for v in data.values()
    )
    if not ok:
        raise ScenarioError(
            f"{path}: corrupt baseline (needs t_s and channels of numbers of equal length)"
        )
    return data


def case_metrics(run: Run, extra: dict[str, float], scenario=None) -> dict[str, float]:
    """Flat ``{metric: value}`` of one run (``iae.x``-style keys for the per-axis ones).

    With its ``scenario``, also the smallest separation between any two aircraft.
    """
    m = metrics.summary(run)
    if scenario is not None:
        hops = scenario.build_topology().hops()
        sep = metrics.safety(run, hops, scenario.safety)["min_separation"]
        extra = {**extra, "min_separation_m": sep["min_separation_m"]}
    out = {f"{k}.{a}": v for k in ("iae", "itae") for a, v in m[k].items()}
    out.update({k: m[k] for k in ("final_error_m", "max_error_m", "settling_time_s")})
    horizon = run.t_s <= run.horizon_s + 1e-9
    err = metrics.position_error_norm(run)[horizon]
    late = err[int((1 - LATE_FRACTION) * len(err)) :]
    out["late_max_error_m"] = float(late.max()) if late.size else float("inf")
    out["status_ok"] = 0.0 if run.failure else 1.0
    out["held"] = 1.0 if run.verdict is not None and run.verdict.held else 0.0
    out.update(extra)
    return out


def baseline_series(run: Run, rate_hz: int) -> dict[str, list[float]]:
    """The compact reference channels of a run: each follower's position error, per axis.

    Over the scenario's horizon (a run that the criterion lets go on is compared on the
    horizon the baseline was written for).
    """
    step = max(1, round(1.0 / (rate_hz * (run.t_s[1] - run.t_s[0]))))
    k = int(np.searchsorted(run.t_s, run.horizon_s + 1e-9, side="right"))
    sigma = run.sigma[:k:step, :, :3]
    series = {"t_s": run.t_s[:k:step].round(6).tolist()}
    for i in range(sigma.shape[1]):
        for j, axis in enumerate("xyz"):
            series[_channel(axis, i)] = sigma[:, i, j].round(6).tolist()
    return series


def _channel(axis: str, follower: int) -> str:
    return f"sigma_{axis}_uav{follower + 1}_m"


def check_baseline_channels(path: Path, n_followers: int) -> None:
    """A stored baseline must hold exactly the channels a run of its case gives (else exit 2).

    Checked before any case runs: a channel added or missing is a baseline that does not
    belong to the case (rewrite it with ``--write-baseline``), not a failed check.
    """
    stored = set(read_baseline(path))
    expected = {"t_s"} | {_channel(a, i) for i in range(n_followers) for a in "xyz"}
    if stored != expected:
        extra, missing = sorted(stored - expected), sorted(expected - stored)
        raise ScenarioError(
            f"{path}: the baseline's channels are not those of its case "
            f"({n_followers} followers): {f'extra {extra}' if extra else ''}"
            f"{'; ' if extra and missing else ''}{f'missing {missing}' if missing else ''}; "
            "rewrite it with --write-baseline"
        )


def baseline_key(overrides: dict, aircraft_file: str | None = None) -> str:
    """The key of a case's baselines: ``""`` for the shipped inputs, else 10 hex digits.

    The SHA-256 of the ``--set`` overrides (canonical JSON, the law's ``controller.law``
    among them) and of the bytes of the aircraft file flown instead of the built-in one.
    """
    if not overrides and not aircraft_file:
        return ""
    h = hashlib.sha256(json.dumps(overrides, sort_keys=True, default=str).encode())
    if aircraft_file:
        h.update(read_file_bytes(Path(aircraft_file), "--aircraft-file"))
    return h.hexdigest()[:10]


def baseline_path(case: tuple[str, str, str], folder: Path = BASELINES, key: str = "") -> Path:
    """Where a case's baseline lives: ``folder/SCENARIO-PLANT[-AIRCRAFT][-KEY].json``."""
    name = "-".join(c for c in (*case, key) if c)
    return Path(folder) / (safe_name(name) + ".json")


def compare(
    reference: dict, value: dict, tol: float, per_channel: dict[str, float] | None = None
) -> list[dict[str, float]]:
    """Samples whose channels differ by more than their tolerance.

    ``tol`` applies to every channel unless a key of ``per_channel`` is a prefix of its name.
    Returns rows of time, channel, reference, value and delta.
    """
    rows = []
    if len(reference["t_s"]) != len(value["t_s"]):
        return [
            {
                "channel": "t_s",
                "time_s": float("nan"),
                "reference": len(reference["t_s"]),
                "value": len(value["t_s"]),
                "delta": float("inf"),
            }
        ]
    t = np.array(value["t_s"])
    for name in sorted(set(value) - set(reference)):
        rows.append(
            {
                "channel": f"{name} (not in the baseline)",
                "time_s": float("nan"),
                "reference": float("nan"),
                "value": float("nan"),
                "delta": float("inf"),
            }
        )
    for name, ref in reference.items():
        if name == "t_s":
            continue
        ref_a, val_a = np.array(ref), np.array(value.get(name, [np.nan] * len(ref)))
        delta = np.abs(val_a - ref_a)
        limit = next((t for p, t in (per_channel or {}).items() if name.startswith(p)), tol)
        for k in np.flatnonzero(~(delta <= limit)):
            rows.append(
                {
                    "channel": name,
                    "time_s": float(t[k]),
                    "reference": float(ref_a[k]),
                    "value": float(val_a[k]),
                    "delta": float(delta[k]),
                }
            )
    return rows


def run_case(
    case: tuple[str, str, str],
    overrides: dict,
    configs: dict[str, str],
    wanted: set[str] = frozenset(),
) -> tuple[Run, dict[str, float]]:
    """Run one case and return its run and flat metrics.

    The costly metrics are computed only if they are in ``wanted``: ``observed_delay_margin_s``
    (the delay axis of ``wingman margins``: bisected fixed delays, several runs, judged by the
    held criterion) and, for the ideal model, the certified margins of ``CERTIFIED``.
    ``configs`` maps an aircraft name to the file to fly instead of the built-in one.
    """
    from wingman.validation.studies.margins import axis_margin

    scenario, plant, aircraft = case
    s = load_scenario(scenario, overrides)
    ref = configs.get(aircraft, aircraft)
    config = None if plant == "ideal" else load_aircraft(ref)
    extra = {}
    name = "ideal" if plant == "ideal" else (ref if plant == "jsbsim" else f"{plant}:{ref}")
    if OBSERVED_MARGIN in wanted:
        row = axis_margin(scenario, overrides, name, "delay", workers=None)
        extra[OBSERVED_MARGIN] = row["critical"]
    for metric in sorted(m for m in wanted if m.startswith(MARGIN_PREFIX)):
        axis = metric.removeprefix(MARGIN_PREFIX)
        row = axis_margin(scenario, overrides, name, axis, workers=None)
        held = row["held_up_to"]  # None: not held even at the bottom of the range
        extra[metric] = float("-inf") if held is None else held
    if plant == "ideal":
        run = simulate(s)[0]
        if wanted & set(CERTIFIED):
            st = stability_result(s, simulate_checks=False)
            extra.update({k: st[k] for k in CERTIFIED})
        return run, case_metrics(run, extra, s)
    from wingman.validation.loop.flight import fidelity, fly

    jsb, ideal = fly(s, config, plant=plant)
    return jsb, case_metrics(jsb, {**extra, **fidelity(jsb, ideal)}, s)


def check(
    bounds_file: Path = DEFAULT_BOUNDS,
    scenarios: list[str] | None = None,
    overrides: dict | None = None,
    aircraft_files: list[str] | None = None,
    write_baseline: bool = False,
    out: Path | None = None,
    baselines: Path | None = None,
) -> dict[str, Any]:
    """Run every case of the bounds file; returns the bound and baseline tables and ``ok``.

    Baselines are read from ``baselines`` (default: the shipped ones) under each case's
    :func:`baseline_key`; ``write_baseline`` writes them there instead of comparing, and needs
    ``baselines`` (the shipped folder is part of the package). ``written`` lists the files
    written, ``missing`` the cases without a baseline.
    """
    if write_baseline and baselines is None:
        raise ScenarioError(
            "--write-baseline needs --baselines DIR: the shipped baselines are part of the "
            "package (in a checkout, refresh them with --baselines validation/baselines)"
        )
    folder = Path(baselines) if baselines is not None else BASELINES
    if baselines is not None and not write_baseline and not folder.is_dir():
        raise ScenarioError(f"--baselines {folder}: no such folder (write one: --write-baseline)")
    bounds, baseline = load_bounds(bounds_file)
    if scenarios:
        chosen = [b for b in bounds if b.scenario in scenarios]
        if not chosen:
            raise ScenarioError(
                f"--scenarios {' '.join(scenarios)} selects no case of {bounds_file} "
                f"(its scenarios: {', '.join(sorted({b.scenario for b in bounds}))})"
            )
        bounds = chosen
    configs = {load_aircraft(p).name: p for p in aircraft_files or []}
    unused = set(configs) - {b.aircraft for b in bounds}
    if unused:
        flown = ", ".join(sorted({b.aircraft for b in bounds if b.aircraft})) or "none"
        raise ScenarioError(
            f"--aircraft-file: no case of {bounds_file} flies {', '.join(sorted(unused))} "
            f"(its aircraft: {flown})"
        )
    cases = list(dict.fromkeys(b.case for b in bounds))
    paths = {
        c: baseline_path(c, folder, baseline_key(overrides or {}, configs.get(c[2]))) for c in cases
    }
    for case in cases if not write_baseline else []:  # before any work: exit 2, not a fail
        if paths[case].exists():
            n = load_scenario(case[0], overrides or {}).n_followers
            check_baseline_channels(paths[case], n)
    rows, diffs, runs, written, missing = [], [], {}, [], []
    for case in cases:
        wanted = {b.metric for b in bounds if b.case == case}
        run, values = run_case(case, overrides or {}, configs, wanted)
        runs[case] = run
        for b in (b for b in bounds if b.case == case):
            v = values.get(b.metric)
            if v is None and b.metric not in values and not b.metric.startswith(MARGIN_PREFIX):
                raise ScenarioError(
                    f"{bounds_file}: unknown metric {b.metric!r} "
                    f"(known: {', '.join(sorted({*values, OBSERVED_MARGIN}))})"
                )
            v = float("inf") if v is None else float(v)
            ok = (b.max is None or v <= b.max) and (b.min is None or v >= b.min)
            limit = b.max if b.max is not None else b.min
            margin = (b.max - v) if b.max is not None else (v - b.min)
            rows.append(
                {
                    "case": "/".join(c for c in case if c),
                    "metric": b.metric,
                    "value": v,
                    "bound": limit,
                    "kind": "max" if b.max is not None else "min",
                    "margin": margin,
                    "pass": ok,
                    "why": b.why,
                }
            )
        series = baseline_series(run, baseline["rate_hz"])
        path = paths[case]
        if write_baseline:
            text = json.dumps(series, separators=(",", ":")) + "\n"
            OutputFolder(folder).write_text(path.name, text)
            written.append(str(path))
        elif not path.exists():
            missing.append(str(path))
            diffs.append(
                {
                    "case": "/".join(c for c in case if c),
                    "channel": "(missing)",
                    "time_s": float("nan"),
                    "reference": float("nan"),
                    "value": float("nan"),
                    "delta": float("inf"),
                }
            )
        else:
            tol = baseline["tolerance_m"].get(case[1], baseline["tolerance_m"]["jsbsim"])
            per_channel = baseline.get("channel_tolerance_m", {}).get(case[1], {})
            for d in compare(read_baseline(path), series, tol, per_channel):
                diffs.append({"case": "/".join(c for c in case if c), **d})
    ok = all(r["pass"] for r in rows) and not diffs
    result = {
        "ok": ok,
        "bounds": rows,
        "baseline_diffs": diffs,
        "baselines": str(folder),
        "written": written,
        "missing": missing,
    }
    if not ok and out is not None:
        _leave_evidence(out, result, runs)
    return result


def _leave_evidence(out: Path, result: dict, runs: dict) -> None:
    """On failure, the tables and every case's time series under ``out`` for inspection."""
    from wingman.validation.loop.flight import save_runs

    folder = OutputFolder(out)
    folder.write_text("check.json", dumps(result, indent=2, default=str))
    folder.write_text("check.txt", format_tables(result))
    save_runs(out, {"-".join(c for c in case if c): run for case, run in runs.items()})


def format_tables(result: dict, max_diffs: int = 20) -> str:
    """The bound table and the channels over tolerance, as text."""
    lines = [f"{'case':28s} {'metric':26s} {'value':>12s} {'bound':>12s} {'margin':>12s}  result"]
    for r in result["bounds"]:
        lines.append(
            f"{r['case']:28s} {r['metric']:26s} {r['value']:12.5g} "
            f"{r['kind']} {r['bound']:8.5g} {r['margin']:12.4g}  "
            f"{'pass' if r['pass'] else 'FAIL'}"
        )
    diffs = result["baseline_diffs"]
    if diffs:
        lines.append("")
        lines.append(
            f"{len(diffs)} baseline samples over tolerance"
            f"{f' (first {max_diffs})' if len(diffs) > max_diffs else ''}:"
        )
        lines.append(
            f"{'case':28s} {'channel':20s} {'time_s':>8s} {'reference':>12s} "
            f"{'value':>12s} {'delta':>10s}"
        )
        for d in diffs[:max_diffs]:
            lines.append(
                f"{d['case']:28s} {d['channel']:20s} {d['time_s']:8.2f} "
                f"{d['reference']:12.5g} {d['value']:12.5g} {d['delta']:10.3g}"
            )
    for path in result.get("missing", []):
        lines.append(
            f"no baseline {path}: write it with --write-baseline --baselines DIR "
            "(a run with --set or --aircraft-file has baselines of its own)"
        )
    for path in result.get("written", []):
        lines.append(f"wrote {path}")
    lines.append("")
    lines.append("check passed" if result["ok"] else "check FAILED")
    return "\n".join(lines)


def junit_xml(result: dict) -> str:
    """The check as JUnit XML for CI systems: one test case per bound and per baseline.

    A bound that fails, or a baseline with samples over tolerance (or none stored), is a
    ``<failure>`` naming the value, the bound and its rationale.
    """
    from xml.etree import ElementTree as ET

    suite = ET.Element("testsuite", name="wingman check")
    failures = 0
    for r in result["bounds"]:
        case = ET.SubElement(suite, "testcase", classname=r["case"], name=r["metric"])
        if not r["pass"]:
            failures += 1
            ET.SubElement(
                case,
                "failure",
                message=(f"{r['metric']} = {r['value']:.6g}, {r['kind']} {r['bound']:.6g}"),
            ).text = r["why"]
    cases = dict.fromkeys(r["case"] for r in result["bounds"])
    for name in cases:
        case = ET.SubElement(suite, "testcase", classname=name, name="baseline")
        over = [d for d in result["baseline_diffs"] if d["case"] == name]
        if over:
            failures += 1
            worst = max(over, key=lambda d: d["delta"])
            ET.SubElement(
                case,
                "failure",
                message=(
                    f"{len(over)} samples over tolerance (worst: {worst['channel']} "
                    f"at {worst['time_s']:.2f} s, delta {worst['delta']:.3g} m)"
                ),
            )
    suite.set("tests", str(len(suite)))
    suite.set("failures", str(failures))
    return ET.tostring(suite, encoding="unicode", xml_declaration=True) + "\n"
