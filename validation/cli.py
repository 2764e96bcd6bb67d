"""The ``wingman`` command line: thin wrappers over functions that tests call directly.

Exit codes (:data:`EXIT_CODES`): 0 ok, 1 a check failed, 2 bad input (one line on stderr naming
the file, key and problem), 3 an internal error (one line; the traceback only with ``--debug``).
``--json`` prints exactly one strict JSON object on stdout; progress goes to stderr. Python
warnings never reach the terminal raw: they are counted in one note on stderr (``--debug`` shows
them).
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from wingman.aircraft.envelope import TrimFailureError
from wingman.validation.loop import metrics
from wingman.validation.loop.criterion import describe
from wingman.validation.loop.scenario import (
    Scenario,
    ScenarioError,
    aircraft_path,
    builtin_specs,
    is_path,
    load_aircraft,
    load_scenario,
    paper_table4,
    parse_override,
    require_jsbsim_model,
)
from wingman.validation.loop.simulate import simulate
from wingman.validation.output import FORMATS, dumps, format_table, safe_name, writable_dir
from wingman.validation.studies.certify import stability_result
from wingman.validation.studies.workers import parse_scheduler

EXIT_CODES = {0: "ok", 1: "a check failed", 2: "bad input", 3: "internal error"}
BAD_INPUT = (ScenarioError, TrimFailureError)
MAX_SWEEP_POINTS = 1000
MAX_WORKERS = 256


def folder(text: str) -> str:
    """An output folder argument: a non-empty path (``--out ""`` is not the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a folder, got an empty path")
    return text


def ideal_result(scenario: Scenario) -> dict[str, Any]:
    """Run a scenario on the ideal model and return its JSON summary (``wingman ideal``)."""
    run = simulate(scenario)[0]
    return {
        "scenario": scenario.name,
        "plant": run.plant,
        "status": "failed" if run.failure else "ok",
        "failure": run.failure,
        "coupling_gain": scenario.controller.coupling_gain,
        "coupling_form": scenario.controller.coupling_form,
        "law": scenario.controller.law,
        "delay_kind": scenario.delay.kind,
        "tau_s": scenario.nominal_tau_s(),
        **metrics.summary(
            run, scenario.metrics.settling_fraction, scenario.metrics.observer_fraction
        ),
        "safety": metrics.safety(run, scenario.build_topology().hops(), scenario.safety),
    }


def table4(overrides: dict[str, Any]) -> dict[str, Any]:
    """Table 4: traditional (a = 0) vs proposed controller on the ideal model, and the paper's."""
    rows = {}
    for method, name in (("traditional", "traditional"), ("proposed", "paper")):
        run = simulate(load_scenario(name, overrides))[0]
        m = metrics.summary(run)
        rows[method] = {"iae": m["iae"], "itae": m["itae"]}
    return {"paper": paper_table4(), "ideal": rows}


def parse_sweep(text: str) -> tuple[str, list[Any]]:
    """Parse ``section.key=v1,v2,...`` or ``section.key=start:stop:step`` (stop included).

    At most :data:`MAX_SWEEP_POINTS` values; the bounds and step must be finite numbers.
    """
    key, _ = parse_override(text)
    raw = text.partition("=")[2].strip()
    bad = ScenarioError(f"--sweep expects key=v1,v2,... or key=start:stop:step, got {text!r}")
    if ":" not in raw:
        values = raw.split(",")
        if len(values) > MAX_SWEEP_POINTS:
            raise ScenarioError(
                f"--sweep: {len(values)} points, more than the cap of {MAX_SWEEP_POINTS}"
            )
        return key, [parse_override(f"{key}={v}")[1] for v in values]
    try:
        start, stop, step = (float(v) for v in raw.split(":"))
    except ValueError:
        raise bad from None
    if not all(np.isfinite([start, stop, step])) or step <= 0 or stop < start:
        raise bad
    count = int(np.floor((stop - start) / step + 1e-9)) + 1
    if count > MAX_SWEEP_POINTS:
        raise ScenarioError(
            f"--sweep {text}: {count} points, more than the cap of {MAX_SWEEP_POINTS}"
        )
    return key, [round(start + i * step, 12) for i in range(count)]


def _overrides(pairs: Sequence[str]) -> dict[str, Any]:
    return dict(parse_override(p) for p in pairs)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict):
        return " ".join(f"{k}={_fmt(x)}" for k, x in v.items())
    return "-" if v is None else str(v)


def _emit(result: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(dumps(result))
        return
    for key, value in result.items():
        print(f"{key:24s} {_fmt(value)}")


def _run_one_or_sweep(args: argparse.Namespace, fn: Callable[[Scenario], dict[str, Any]]) -> int:
    overrides = _overrides(args.set)
    if not args.sweep:
        _emit(fn(load_scenario(args.scenario, overrides)), args.json)
        return 0
    key, values = parse_sweep(args.sweep)
    # every point is checked before the first one runs
    scenarios = [load_scenario(args.scenario, {**overrides, key: value}) for value in values]
    results = []
    for i, (value, scenario) in enumerate(zip(values, scenarios, strict=True)):
        print(f"[{i + 1}/{len(values)}] {key}={value}", file=sys.stderr)
        results.append(fn(scenario))
    if args.json:
        print(
            dumps({"scenario": args.scenario, "sweep": key, "values": values, "results": results})
        )
    else:
        cols = [k for k, v in results[0].items() if not isinstance(v, list | dict)]
        print("  ".join(f"{c:>14.14s}" for c in [key.split(".")[-1], *cols]))
        for value, res in zip(values, results, strict=True):
            print("  ".join(f"{_fmt(v):>14.14s}" for v in [value, *(res[c] for c in cols)]))
    return 0


def _check_workers(workers: int | None) -> None:
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise ScenarioError(f"--workers must be in [1, {MAX_WORKERS}], got {workers}")


def _cmd_ideal(args: argparse.Namespace) -> int:
    return _run_one_or_sweep(args, ideal_result)


def _cmd_stability(args: argparse.Namespace) -> int:
    return _run_one_or_sweep(args, lambda s: stability_result(s, not args.no_simulate))


def _cmd_fly(args: argparse.Namespace) -> int:
    from wingman.validation.loop.flight import fly_result  # imports JSBSim only when flying

    config = load_aircraft(args.aircraft)
    scenario = load_scenario(args.scenario, _overrides(args.set))
    save = writable_dir(Path(args.save), "--save") if args.save else None
    result = fly_result(scenario, config, save, args.plant)
    _emit(result, args.json)
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    from wingman.aircraft.identify import identify, toml_table, write_all_tables

    config = load_aircraft(args.name)
    require_jsbsim_model(config)
    target = Path(args.name) if is_path(args.name) else aircraft_path(args.name)
    if args.write and not os.access(target, os.W_OK):
        raise ScenarioError(f"{target}: cannot write the identified tables there")
    print(
        f"identifying {config.name} at {config.trim.altitude_m:.0f} m, "
        f"{config.trim.speed_mps:.1f} m/s",
        file=sys.stderr,
    )
    updated, report = identify(config)
    for table in ("authority", "gains", "stall", "pointmass"):
        print(toml_table(table, getattr(updated, table)))
    print(f"# sensitivities: {report['sensitivities']}")
    print(f"# 63 % rise of the acceleration steps (s): {report['rise_time_s']}")
    print(f"# along-track authority (m/s^2): {report['authority']}")
    if args.write:
        write_all_tables(target, updated)
        print(f"wrote {target}", file=sys.stderr)
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from wingman.validation.studies.check import DEFAULT_BOUNDS, check, format_tables

    writable_dir(Path(args.out), "--out")
    result = check(
        Path(args.bounds) if args.bounds else DEFAULT_BOUNDS,
        args.scenarios,
        _overrides(args.set),
        args.aircraft_file,
        args.write_baseline,
        Path(args.out),
    )
    if args.json:
        print(dumps(result, default=str))
    else:
        print(format_tables(result))
    if not result["ok"]:
        print(f"wingman: check failed; tables and time series in {args.out}", file=sys.stderr)
    return 0 if result["ok"] else 1


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    from wingman.aircraft.adapter import jsbsim_version
    from wingman.reports.montecarlo import build_summary
    from wingman.validation.studies import montecarlo as mc

    if args.workers is not None and args.scheduler:
        raise ScenarioError("--workers and --scheduler exclude each other")
    _check_workers(args.workers)
    spec = mc.load_spec(args.spec, args.n)
    out = writable_dir(Path(args.out or f"out/montecarlo/{safe_name(spec.name)}"), "--out")
    if args.scheduler:
        parse_scheduler(args.scheduler)
    where = args.scheduler or f"{args.workers or os.cpu_count()} local processes"
    print(
        f"{spec.name}: {spec.n} samples x {len(spec.plants)} plants on {where} -> {out}",
        file=sys.stderr,
    )
    mc.run_batch(spec, out, args.workers, args.scheduler, args.resume)
    df = mc.read_results(out)
    from importlib.metadata import version

    footer = {
        "wingman_version": version("wingman"),
        "jsbsim_version": jsbsim_version(),
        "command": f"wingman montecarlo {args.spec} --n {spec.n} --out {out}",
    }
    text = describe(load_scenario(spec.base, spec.overrides).criterion)
    build_summary(
        out, spec, df, mc.wilson_interval, lambda k: mc.sample_overrides(spec, k), footer, text
    )
    frame = mc.held_table(df)
    if args.format:
        print(format_table(frame, args.format))
    else:
        for r in frame.to_dict("records"):
            print(
                f"{r['plant']} {r['aircraft']}: formation held in "
                f"{100 * (1 - r['p_not_held']):.1f} % of {r['runs']} runs"
            )
    print(f"results: {out} (parquet parts), {out / 'summary.html'}", file=sys.stderr)
    return 0


def margins_frame(result: dict[str, Any]):
    """The rows of ``wingman margins`` as a DataFrame (one row per axis and plant)."""
    import pandas as pd

    rows = []
    for r in result["rows"]:
        lo, hi = r["bracket"] or (None, None)
        rows.append(
            {
                "axis": r["axis"],
                "direction": r["direction"],
                "plant": r["plant"],
                "aircraft": r["aircraft"],
                "critical": r["critical"],
                "held_up_to": r["held_up_to"],
                "bracket_lo": lo,
                "bracket_hi": hi,
                "tolerance": r["tolerance"],
                "runs": r["runs"],
            }
        )
    return pd.DataFrame(rows)


def _cmd_margins(args: argparse.Namespace) -> int:
    from wingman.validation.studies.margins import margins_result

    if args.workers is not None and args.scheduler:
        raise ScenarioError("--workers and --scheduler exclude each other")
    _check_workers(args.workers)
    if args.scheduler:
        parse_scheduler(args.scheduler)
    for name in args.aircraft:
        load_aircraft(name)
    kinds = args.plant or ["ideal", "jsbsim"]
    plants = (["ideal"] if "ideal" in kinds else []) + (
        (args.aircraft or ["c172p"]) if "jsbsim" in kinds else []
    )
    out = writable_dir(Path(args.out), "--out") if args.out else None
    result = margins_result(
        args.scenario, args.axis, plants, args.workers, args.scheduler, args.seeds
    )
    if out is not None:
        (out / "margins.json").write_text(dumps(result, indent=2))
    if args.json:
        print(dumps(result))
        return 0
    if args.format:
        print(format_table(margins_frame(result), args.format))
        return 0
    print(f"criterion: {result['criterion']}")
    print(f"{'axis':16s} {'plant':14s} {'critical':>10s} {'bracket':>22s} {'runs':>5s}")
    for r in result["rows"]:
        label = r["axis"] + (f":{r['direction']}" if r["direction"] else "")
        plant = r["aircraft"] or r["plant"]
        critical = "-" if r["critical"] is None else f"{r['critical']:.4g}"
        if r["critical"] is None:
            bracket = f"held up to {r['held_up_to']:g}"
        elif r["bracket"] is None:
            bracket = r.get("note", "")
        else:
            bracket = f"[{r['bracket'][0]:.4g}, {r['bracket'][1]:.4g}]"
        print(f"{label:16s} {plant:14s} {critical:>10s} {bracket:>22s} {r['runs']:5d}")
    return 0


def table4_frame(result: dict[str, Any]):
    """Table 4 as a DataFrame: one row per source and method, IAE and ITAE per axis."""
    import pandas as pd

    rows = []
    for source, methods in (("paper", result["paper"]), ("ideal", result["ideal"])):
        for method, r in methods.items():
            rows.append(
                {
                    "source": source,
                    "method": method,
                    **{f"{k.upper()} {a}": r[k][a] for k in ("iae", "itae") for a in "xyz"},
                }
            )
    return pd.DataFrame(rows)


def _cmd_table4(args: argparse.Namespace) -> int:
    result = table4(_overrides(args.set))
    if args.json:
        print(dumps(result))
        return 0
    if args.format:
        print(format_table(table4_frame(result), args.format))
        return 0
    print(
        f"{'metric':8s} {'method':12s} {'axis':4s} {'paper':>10s} {'ideal':>10s} "
        f"{'ideal/paper':>11s}"
    )
    for kind in ("iae", "itae"):
        for method in ("traditional", "proposed"):
            for axis in ("x", "y", "z"):
                p = result["paper"][method][kind][axis]
                o = result["ideal"][method][kind][axis]
                print(f"{kind:8s} {method:12s} {axis:4s} {p:10.1f} {o:10.1f} {o / p:11.3f}")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from wingman.validation.studies.validate import validate

    _check_workers(args.workers)
    for law in args.law:  # a law that does not exist or cannot be built: exit 2 now
        load_scenario("paper", {"controller.law": law})
    out = writable_dir(Path(args.out), "--out")
    command = "wingman validate " + " ".join(
        [
            *args.scenarios,
            *(f"--aircraft {a}" for a in args.aircraft),
            *(f"--law {law}" for law in args.law),
            f"--out {args.out}",
            *(["--quick"] if args.quick else []),
        ]
    )
    summary = validate(
        out, args.quick, args.scenarios, args.aircraft, args.workers, command, tuple(args.law)
    )
    plants = ["ideal", *summary["aircraft"]]
    print(f"{'claim':14s} " + " ".join(f"{p:>26s}" for p in plants))
    for row in summary["audit"]:
        cells = " ".join(f"{row['cells'][p]['verdict']:>26s}" for p in plants)
        print(f"{row['claim']:14s} {cells}")
    print(f"report: {out / 'index.html'}", file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``wingman`` (on call, never at import)."""
    from wingman import __version__

    parser = _OneLineParser(prog="wingman", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"wingman {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    def add_set(p: argparse.ArgumentParser, help_text: str) -> None:
        p.add_argument(
            "--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help=help_text
        )

    def scenario_cmd(name: str, help_text: str, sweep: bool = True) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text)
        p.add_argument("scenario", help="built-in scenario name or path to a .toml file")
        p.add_argument("--json", action="store_true", help="print one JSON object")
        add_set(p, "override a scenario key (repeatable)")
        if sweep:
            p.add_argument(
                "--sweep",
                metavar="KEY=V1,V2|START:STOP:STEP",
                help="run once per value of a scenario key",
            )
        return p

    scenario_cmd("ideal", "ideal-model run of a scenario").set_defaults(func=_cmd_ideal)
    stab = scenario_cmd("stability", "LMI-certified tau, Eq. 26-27 bound, exact delay margin")
    stab.add_argument(
        "--no-simulate",
        action="store_true",
        help="skip the simulations just below and above the margin",
    )
    stab.set_defaults(func=_cmd_stability)
    fly = scenario_cmd("fly", "JSBSim run of a scenario, with the ideal run alongside", False)
    fly.add_argument("--aircraft", default="c172p", help="aircraft name (aircraft/NAME.toml)")
    fly.add_argument(
        "--save", type=folder, metavar="DIR", help="write both runs' time series (CSV) here"
    )
    fly.add_argument(
        "--plant",
        choices=["jsbsim", "pointmass"],
        default="jsbsim",
        help="JSBSim 6-DoF (default) or the airframe's Appendix A point mass",
    )
    fly.set_defaults(func=_cmd_fly)
    ident = sub.add_parser("identify", help="measure an aircraft's authority and inner-loop gains")
    ident.add_argument("name", help="aircraft name (aircraft/NAME.toml)")
    ident.add_argument("--write", action="store_true", help="rewrite the TOML's tables")
    ident.set_defaults(func=_cmd_identify)
    chk = sub.add_parser("check", help="regression bounds and baselines; exit 1 on violation")
    chk.add_argument("--bounds", help="bounds file (default validation/bounds.toml)")
    chk.add_argument("--scenarios", nargs="*", help="only the cases of these scenarios")
    add_set(chk, "override a key of every case's scenario (repeatable)")
    chk.add_argument(
        "--aircraft-file",
        action="append",
        default=[],
        metavar="TOML",
        help="fly this aircraft file for cases of its aircraft (repeatable)",
    )
    chk.add_argument(
        "--write-baseline",
        action="store_true",
        help="rewrite the stored baselines from this run (review the diff)",
    )
    chk.add_argument("--json", action="store_true")
    chk.add_argument(
        "--out", type=folder, default="out/check", help="where a failure leaves its evidence"
    )
    chk.set_defaults(func=_cmd_check)
    mcp = sub.add_parser("montecarlo", help="Monte Carlo batch over delays, gusts, turbulence")
    specs = ", ".join(builtin_specs())
    mcp.add_argument("spec", help=f"built-in spec ({specs}) or a path")
    mcp.add_argument("--n", type=int, help="number of samples (default: the spec's)")
    mcp.add_argument("--workers", type=int, help="local processes (default: one per core)")
    mcp.add_argument("--scheduler", metavar="ADDR", help="dask.distributed scheduler address")
    mcp.add_argument("--out", type=folder, help="results folder (default out/montecarlo/NAME)")
    mcp.add_argument("--resume", action="store_true", help="skip the runs already stored")
    mcp.add_argument("--format", choices=FORMATS, help="print the summary as table|json|csv|...")
    mcp.set_defaults(func=_cmd_montecarlo)
    mar = sub.add_parser("margins", help="how far the formation holds along each axis")
    mar.add_argument("scenario", help="built-in scenario name or path to a .toml file")
    mar.add_argument(
        "--axis",
        action="append",
        default=[],
        metavar="AXIS[:DIR][=LO:HI[:TOL]]",
        help="delay, gust (or gust:head|tail|left|right|up|down), turbulence, initial-error, "
        "coupling (repeatable; default all)",
    )
    mar.add_argument(
        "--plant",
        action="append",
        choices=["ideal", "jsbsim"],
        help="plants to search (repeatable; default ideal and jsbsim)",
    )
    mar.add_argument(
        "--aircraft", action="append", default=[], help="JSBSim aircraft (default c172p)"
    )
    mar.add_argument("--seeds", type=int, default=5, help="seeds per point of a stochastic axis")
    mar.add_argument("--json", action="store_true", help="print one JSON object")
    mar.add_argument("--workers", type=int, help="local processes (default: one per core)")
    mar.add_argument("--scheduler", metavar="ADDR", help="dask.distributed scheduler address")
    mar.add_argument("--out", type=folder, help="also write margins.json here")
    mar.add_argument("--format", choices=FORMATS, help="print the rows as table|json|csv|...")
    mar.set_defaults(func=_cmd_margins)
    t4 = sub.add_parser("table4", help="Table 4: traditional vs proposed IAE/ITAE, paper vs ideal")
    t4.add_argument("--json", action="store_true")
    t4.add_argument("--format", choices=FORMATS, help="print the table as table|json|csv|...")
    add_set(t4, "override a scenario key (repeatable)")
    t4.set_defaults(func=_cmd_table4)
    val = sub.add_parser("validate", help="run the built-in scenarios and write summary.json")
    val.add_argument("scenarios", nargs="*", help="scenario names (default: all built-in)")
    val.add_argument("--out", type=folder, default="out/report", help="output directory")
    val.add_argument("--quick", action="store_true", help="the CI-sized set")
    val.add_argument("--aircraft", action="append", default=[], help="aircraft (repeatable)")
    val.add_argument("--workers", type=int, help="processes (default: one per core)")
    val.add_argument(
        "--law",
        action="append",
        default=[],
        metavar="NAME",
        help="also fly this law (built-in, registered, or module:factory) beside the paper's",
    )
    val.set_defaults(func=_cmd_validate)
    return parser


class _OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line and exits 2 (the bad-input code)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        """Print ``wingman: error: ...`` (with where ``--help`` is) and exit 2."""
        self.exit(2, f"wingman: error: {message} (see {self.prog} --help)\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``wingman`` console script; returns the exit code (:data:`EXIT_CODES`).

    ``--debug`` anywhere on the line shows tracebacks and Python warnings as they are.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help, or a usage error already printed in one line
        return int(exc.code or 0)
    with warnings.catch_warnings(record=not debug) as caught:
        if not debug:
            warnings.simplefilter("always")
        try:
            code = args.func(args)
        except BAD_INPUT as exc:
            print(f"wingman: error: {exc}", file=sys.stderr)
            code = 2
        except KeyboardInterrupt:
            print("wingman: interrupted", file=sys.stderr)
            code = 130
        except Exception as exc:
            if debug:
                traceback.print_exc()
            first = str(exc).splitlines()[0] if str(exc) else ""
            print(
                f"wingman: internal error: {type(exc).__name__}: {first} "
                "(rerun with --debug for the traceback)",
                file=sys.stderr,
            )
            code = 3
    if caught:
        kinds = sorted({w.category.__name__ for w in caught})
        print(
            f"wingman: note: {len(caught)} Python warning(s) ({', '.join(kinds)}) were "
            "suppressed; --debug shows them",
            file=sys.stderr,
        )
    return code


def console() -> None:
    """Console-script wrapper: exit with :func:`main`'s code."""
    sys.exit(main())


if __name__ == "__main__":
    console()
