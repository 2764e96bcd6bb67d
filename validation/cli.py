"""The ``wingman`` command line: thin wrappers over functions that tests call directly.

Exit codes (:data:`EXIT_CODES`): 0 ok, 1 a check failed, 2 bad input (one line on stderr naming
the file, key and problem), 3 an internal error (one line; the traceback only with ``--debug``),
130 and 143 interrupted by SIGINT or SIGTERM (finished work kept, the way on printed).
``--json`` prints exactly one strict JSON object on stdout; progress goes to stderr. Python
warnings never reach the terminal raw: they are counted in one note on stderr (``--debug`` shows
them).
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import sys
import traceback
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from wingman.aircraft.envelope import TrimFailureError
from wingman.validation import progress
from wingman.validation.loop import metrics
from wingman.validation.loop.criterion import describe
from wingman.validation.loop.scenario import (
    Scenario,
    ScenarioError,
    aircraft_path,
    builtin_specs,
    did_you_mean,
    is_path,
    load_aircraft,
    load_scenario,
    merge_overrides,
    paper_table4,
    parse_override,
    require_jsbsim_model,
)
from wingman.validation.loop.simulate import simulate
from wingman.validation.output import (
    FORMATS,
    OutOfRange,
    dumps,
    flatten,
    format_record,
    format_table,
    owned_output,
    printable,
    safe_name,
    writable_dir,
)
from wingman.validation.studies.certify import stability_result
from wingman.validation.studies.margins import axes_help
from wingman.validation.studies.workers import Interrupted, interrupts, parse_scheduler

from wingman.folders import OutputFolder

EXIT_CODES = {
    0: "ok",
    1: "a check failed",
    2: "bad input",
    3: "internal error",
    130: "interrupted (SIGINT)",
    143: "terminated (SIGTERM)",
    141: "stdout closed (its reader left)",
}
BAD_INPUT = (ScenarioError, TrimFailureError)
MAX_SWEEP_POINTS = 1000
MAX_WORKERS = 256
MARGIN_RUNS = "runs"  # under margins' --out: the cache of its finished runs
FORMAT_HELP = f"print the result as {'|'.join(FORMATS)} (LaTeX needs booktabs)"


def folder(text: str) -> str:
    """An output folder argument: a non-empty path (``--out ""`` is not the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a folder, got an empty path")
    return text


def scheduler(text: str) -> str:
    """A ``--scheduler`` argument: a Dask address (an empty one is not "the local pool")."""
    try:
        return parse_scheduler(text)
    except ScenarioError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--scheduler ")) from None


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
    bad = ScenarioError(f"--sweep expects key=v1,v2,... or key=start:stop:step, got {text!r}")
    if "=" not in text or not text.partition("=")[0].strip():
        raise bad
    key, _ = parse_override(text)
    raw = text.partition("=")[2].strip()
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
    why = (
        "the bounds and step must be finite numbers"
        if not all(np.isfinite([start, stop, step]))
        else "the step must be positive"
        if step <= 0
        else "the stop must not be below the start"
        if stop < start
        else ""
    )
    if why:
        raise ScenarioError(f"--sweep {text}: {why}")
    points = (stop - start) / step + 1  # a float: a tiny step gives inf, not an overflow
    if not points <= MAX_SWEEP_POINTS + 1e-9:
        raise ScenarioError(
            f"--sweep {text}: {points:.4g} points, more than the cap of {MAX_SWEEP_POINTS}"
        )
    count = int(np.floor(points - 1 + 1e-9)) + 1
    return key, [round(start + i * step, 12) for i in range(count)]


def _overrides(pairs: Sequence[str]) -> dict[str, Any]:
    """``--set`` values as one table, merged by :func:`scenario.merge_overrides`'s rule."""
    return merge_overrides([parse_override(p) for p in pairs])


def _emit(result: dict[str, Any], args: argparse.Namespace) -> None:
    """One result on stdout: ``--json``, ``--format FMT``, else an aligned key/value table."""
    if args.json:
        print(dumps(result))
        return
    print(printable(format_record(result, args.format or "table"), keep_newlines=True))


def _run_one_or_sweep(args: argparse.Namespace, fn: Callable[[Scenario], dict[str, Any]]) -> int:
    overrides = _overrides(args.set)
    if not args.sweep:
        _emit(fn(load_scenario(args.scenario, overrides)), args)
        return 0
    if len(args.sweep) > 1:
        raise ScenarioError(
            f"--sweep given {len(args.sweep)} times ({', '.join(args.sweep)}): one sweep per "
            "command (run a second sweep as its own command, or --set the other key)"
        )
    key, values = parse_sweep(args.sweep[0])
    if key in overrides:
        raise ScenarioError(f"--sweep {key}: {key} is also given by --set; give it once")
    # every point is checked before the first one runs
    scenarios = [load_scenario(args.scenario, {**overrides, key: value}) for value in values]
    results = []
    with progress.Progress(len(values), "point") as bar:
        for i, (value, scenario) in enumerate(zip(values, scenarios, strict=True)):
            try:
                results.append(fn(scenario))
            except ScenarioError as exc:  # found at run time: say which point
                raise ScenarioError(
                    f"--sweep point {i + 1} of {len(values)} ({key}={value}): {exc}"
                ) from None
            bar.step(f"{key}={value}")
    if args.json:
        print(
            dumps({"scenario": args.scenario, "sweep": key, "values": values, "results": results})
        )
    else:
        rows = [{key: value, **flatten(r)[0]} for value, r in zip(values, results, strict=True)]
        text = format_table(rows, args.format or "table")
        print(printable(text, keep_newlines=True))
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
    if not args.save:
        _emit(fly_result(scenario, config, None, args.plant), args)
        return 0
    with owned_output(Path(args.save), "--save", _command(args), args.wait) as save:
        result = fly_result(scenario, config, save.root, args.plant)
    _emit(result, args)
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    from wingman.aircraft.identify import identify, toml_table, write_all_tables

    config = load_aircraft(args.name)
    require_jsbsim_model(config)
    target = Path(args.name) if is_path(args.name) else aircraft_path(args.name)
    if args.write and not os.access(target, os.W_OK):
        raise ScenarioError(f"{target}: cannot write the identified tables there")
    progress.info(
        f"identifying {config.name} at {config.trim.altitude_m:.0f} m, "
        f"{config.trim.speed_mps:.1f} m/s"
    )
    updated, report = identify(config)
    for table in ("authority", "gains", "stall", "pointmass"):
        print(toml_table(table, getattr(updated, table)))
    print(f"# sensitivities: {report['sensitivities']}")
    print(f"# 63 % rise of the acceleration steps (s): {report['rise_time_s']}")
    print(f"# along-track authority (m/s^2): {report['authority']}")
    if args.write:
        write_all_tables(target, updated)
        progress.info(f"wrote {target}")
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    from wingman.validation.studies.check import DEFAULT_BOUNDS, check, format_tables, junit_xml

    junit = Path(args.junit) if args.junit else None
    if junit is not None:
        if junit.is_dir():
            raise ScenarioError(f"--junit {junit}: is a folder (give the XML file's name)")
        writable_dir(junit.parent if str(junit.parent) else Path(), "--junit")
    if args.baselines and args.write_baseline:
        writable_dir(Path(args.baselines), "--baselines")
    with owned_output(Path(args.out), "--out", _command(args), args.wait):
        result = check(
            Path(args.bounds) if args.bounds else DEFAULT_BOUNDS,
            args.scenarios,
            _overrides(args.set),
            args.aircraft_file,
            args.write_baseline,
            Path(args.out),
            Path(args.baselines) if args.baselines else None,
        )
    if junit is not None:
        OutputFolder(junit.parent).write_text(junit.name, junit_xml(result))
    if args.json:
        print(dumps(result, default=str))
    else:
        print(printable(format_tables(result), keep_newlines=True))
    if not result["ok"]:
        print(f"wingman: check failed; tables and time series in {args.out}", file=sys.stderr)
    return 0 if result["ok"] else 1


def _command(args: argparse.Namespace) -> str:
    """The command line being run (for a folder's lock, and the resume hint)."""
    return shlex.join(["wingman", *args.argv])


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    from wingman.aircraft.adapter import jsbsim_version
    from wingman.reports.montecarlo import build_summary
    from wingman.validation.loop.flight import parse_plant
    from wingman.validation.provenance import environment
    from wingman.validation.studies import montecarlo as mc

    if args.workers is not None and args.scheduler:
        raise ScenarioError("--workers and --scheduler exclude each other")
    _check_workers(args.workers)
    spec = mc.load_spec(args.spec, args.n)
    out = Path(args.out or f"out/montecarlo/{safe_name(spec.name)}")
    with owned_output(out, "--out", _command(args), args.wait) as folder:
        mc.run_batch(spec, folder, args.workers, args.scheduler, args.resume)
        df = mc.read_results(out)
        from importlib.metadata import version

        footer = {
            "wingman_version": version("wingman"),
            "jsbsim_version": jsbsim_version(),
            "command": shlex.join(
                ["wingman", "montecarlo", args.spec, "--n", str(spec.n), "--out", str(out)]
            ),
            "environment": environment(
                [load_aircraft(a).model for p in spec.plants if (a := parse_plant(p)[1])]
            ),
        }
        text = describe(load_scenario(spec.base, spec.overrides).criterion)
        build_summary(
            folder,
            spec,
            df,
            mc.wilson_interval,
            lambda k: mc.sample_overrides(spec, k),
            footer,
            text,
        )
    frame = mc.held_table(df)
    if args.format:
        print(format_table(frame, args.format))
    else:
        for r in frame.to_dict("records"):
            print(
                printable(
                    f"{' '.join(p for p in (r['plant'], r['aircraft']) if p)}: formation held in "
                    f"{100 * (1 - r['p_not_held']):.1f} % of {r['runs']} runs"
                )
            )
    progress.info(f"results: {out} (parquet parts), {out / 'summary.html'}")
    return 0


def margins_frame(result: dict[str, Any]):
    """The rows of ``wingman margins`` as a DataFrame (one row per axis and plant).

    ``critical`` and the bracket are the first crossing from the bottom of the range;
    ``held_set`` lists every interval of held points and ``monotone`` says whether there is
    more than that one crossing; a gain axis (turn) has its gain instead.
    """
    import pandas as pd

    rows = []
    for r in result["rows"]:
        lo, hi = r.get("bracket") or (None, None)
        critical = r.get("critical")
        if "held_up_to" in r and lo is None:  # no crossing in the range: beyond one end
            critical = (
                OutOfRange(">", r["range"][1])
                if r["held_up_to"] is not None
                else OutOfRange("<", r["range"][0])
            )
        row = {
            "axis": r["axis"] + (f":{r['direction']}" if r["direction"] else ""),
            "plant": (r["aircraft"] if r["plant"] == "jsbsim" else r["plant"])
            + (f":{r['aircraft']}" if r["plant"] == "pointmass" else ""),
            "reading": r["reading"],
            "critical": critical,
            "held_up_to": r.get("held_up_to"),
            "bracket_lo": lo,
            "bracket_hi": hi,
            "held_set": r.get("held_set_text"),
            "monotone": r.get("monotone"),
            "range_lo": r["range"][0],
            "range_hi": r["range"][1],
            "runs": r["runs"],
        }
        if "gain_m_per_deg_s" in r:
            row.update(
                reading="gain (m per deg/s)",
                critical=r["gain_m_per_deg_s"],
                held_set=f"r2 {r['gain_r2']:.4f}" if r["gain_r2"] is not None else None,
                held_up_to=r["protection_from_deg_s"],
            )
        rows.append(row)
    return pd.DataFrame(rows)


def _cmd_margins(args: argparse.Namespace) -> int:
    from wingman.validation.studies.cache import ResultCache
    from wingman.validation.studies.margins import margins_result

    if args.workers is not None and args.scheduler:
        raise ScenarioError("--workers and --scheduler exclude each other")
    _check_workers(args.workers)
    for name in args.aircraft:
        load_aircraft(name)
    kinds = args.plant or ["ideal", "jsbsim"]
    aircraft = args.aircraft or ["c172p"]
    plants = (
        (["ideal"] if "ideal" in kinds else [])
        + (aircraft if "jsbsim" in kinds else [])
        + ([f"pointmass:{a}" for a in aircraft] if "pointmass" in kinds else [])
    )

    def search(cache: ResultCache | None) -> dict[str, Any]:
        return margins_result(
            args.scenario,
            args.axis,
            plants,
            args.workers,
            args.scheduler,
            args.seeds,
            True,
            cache,
            guided=args.fidelity == "multi",
        )

    if args.out:  # every finished run is kept there, and reused by the same command
        with owned_output(Path(args.out), "--out", _command(args), args.wait) as out:
            result = search(ResultCache(out.folder(MARGIN_RUNS)))
            out.write_text("margins.json", dumps(result, indent=2))
    else:
        result = search(None)
    if args.json:
        print(dumps(result))
        return 0
    if args.format:
        print(format_table(margins_frame(result), args.format))
        return 0
    print(f"criterion: {result['criterion']}")
    print(printable(format_table(margins_frame(result), "table"), keep_newlines=True))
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

    if args.workers is not None and args.scheduler:
        raise ScenarioError("--workers and --scheduler exclude each other")
    _check_workers(args.workers)
    for law in args.law:  # a law that does not exist or cannot be built: exit 2 now
        load_scenario("paper", {"controller.law": law})
    out = Path(args.out)
    command = shlex.join(
        [
            "wingman",
            "validate",
            *args.scenarios,
            *(w for a in args.aircraft for w in ("--aircraft", a)),
            *(w for law in args.law for w in ("--law", law)),
            "--out",
            args.out,
            *(["--quick"] if args.quick else []),
        ]
    )
    with owned_output(out, "--out", _command(args), args.wait) as folder:
        summary = validate(
            folder,
            args.quick,
            args.scenarios,
            args.aircraft,
            args.workers,
            command,
            tuple(args.law),
            figures=("svg", "pdf") if args.figures == "pdf" else ("svg",),
            series=args.series,
            cache_dir=writable_dir(Path(args.cache), "--cache") if args.cache else None,
            fresh=args.fresh,
            scheduler=args.scheduler,
        )
    plants = ["ideal", *summary["aircraft"]]
    print(f"{'claim':14s} " + " ".join(f"{p:>26s}" for p in plants))
    for row in summary["audit"]:
        cells = " ".join(f"{row['cells'][p]['verdict']:>26s}" for p in plants)
        print(f"{row['claim']:14s} {cells}")
    progress.info(f"report: {out / 'index.html'}")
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
        p.add_argument("--format", choices=FORMATS, help=FORMAT_HELP)
        add_set(p, "override a scenario key (repeatable)")
        if sweep:
            p.add_argument(
                "--sweep",
                action="append",
                default=[],
                metavar="KEY=V1,V2|START:STOP:STEP",
                help="run once per value of a scenario key (one sweep per command)",
            )
        return p

    def add_wait(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--wait",
            action="store_true",
            help="if another command is writing the output folder, wait for it (else exit 2)",
        )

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
    add_wait(fly)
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
        help="write the baselines of this run to --baselines DIR (review the diff)",
    )
    chk.add_argument(
        "--baselines",
        type=folder,
        metavar="DIR",
        help="read (and with --write-baseline write) baselines here; default: the shipped ones",
    )
    chk.add_argument("--junit", metavar="FILE", help="also write the result as JUnit XML")
    chk.add_argument("--json", action="store_true")
    chk.add_argument(
        "--out", type=folder, default="out/check", help="where a failure leaves its evidence"
    )
    add_wait(chk)
    chk.set_defaults(func=_cmd_check)
    mcp = sub.add_parser("montecarlo", help="Monte Carlo batch over delays, gusts, turbulence")
    specs = ", ".join(builtin_specs())
    mcp.add_argument("spec", help=f"built-in spec ({specs}) or a path")
    mcp.add_argument("--n", type=int, help="number of samples (default: the spec's)")
    mcp.add_argument("--workers", type=int, help="local processes (default: one per core)")
    mcp.add_argument(
        "--scheduler", type=scheduler, metavar="ADDR", help="dask.distributed scheduler address"
    )
    mcp.add_argument("--out", type=folder, help="results folder (default out/montecarlo/NAME)")
    mcp.add_argument("--resume", action="store_true", help="skip the runs already stored")
    mcp.add_argument("--format", choices=FORMATS, help=FORMAT_HELP)
    add_wait(mcp)
    mcp.set_defaults(func=_cmd_montecarlo)
    mar = sub.add_parser("margins", help="how far the formation holds along each axis")
    mar.add_argument("scenario", help="built-in scenario name or path to a .toml file")
    mar.add_argument(
        "--axis",
        action="append",
        default=[],
        metavar="AXIS[:DIR][=LO:HI[:TOL]]",
        help=f"repeatable; default: the axes that apply to the plants. {axes_help()}",
    )
    mar.add_argument(
        "--plant",
        action="append",
        choices=["ideal", "jsbsim", "pointmass"],
        help="plants to search (repeatable; default ideal and jsbsim; pointmass: the "
        "airframe's Appendix A point mass)",
    )
    mar.add_argument(
        "--aircraft", action="append", default=[], help="JSBSim aircraft (default c172p)"
    )
    mar.add_argument(
        "--seeds",
        type=int,
        default=10,
        help="seeds per point of a stochastic axis (the first alone when it holds at no tolerance)",
    )
    mar.add_argument(
        "--fidelity",
        choices=["multi", "single"],
        default="multi",
        help="multi: a JSBSim search flies the point mass's scan first and JSBSim only where "
        "it changes (default); single: JSBSim flies the whole search",
    )
    mar.add_argument("--json", action="store_true", help="print one JSON object")
    mar.add_argument("--workers", type=int, help="local processes (default: one per core)")
    mar.add_argument(
        "--scheduler", type=scheduler, metavar="ADDR", help="dask.distributed scheduler address"
    )
    mar.add_argument(
        "--out", type=folder, help="write margins.json here, and keep every finished run"
    )
    mar.add_argument("--format", choices=FORMATS, help=FORMAT_HELP)
    add_wait(mar)
    mar.set_defaults(func=_cmd_margins)
    t4 = sub.add_parser("table4", help="Table 4: traditional vs proposed IAE/ITAE, paper vs ideal")
    t4.add_argument("--json", action="store_true")
    t4.add_argument("--format", choices=FORMATS, help=FORMAT_HELP)
    add_set(t4, "override a scenario key (repeatable)")
    t4.set_defaults(func=_cmd_table4)
    val = sub.add_parser("validate", help="run the built-in scenarios and write summary.json")
    val.add_argument("scenarios", nargs="*", help="scenario names (default: all built-in)")
    val.add_argument("--out", type=folder, default="out/report", help="output directory")
    val.add_argument("--quick", action="store_true", help="the CI-sized set")
    val.add_argument("--aircraft", action="append", default=[], help="aircraft (repeatable)")
    val.add_argument("--workers", type=int, help="processes (default: one per core)")
    val.add_argument(
        "--scheduler",
        type=scheduler,
        metavar="ADDR",
        help="dask.distributed scheduler address: the runs go to its cluster",
    )
    val.add_argument(
        "--law",
        action="append",
        default=[],
        metavar="NAME",
        help="also fly this law (built-in, registered, or module:factory) beside the paper's",
    )
    val.add_argument(
        "--figures",
        choices=("svg", "pdf"),
        default="svg",
        help="svg (the pages show them) or pdf (a PDF beside each SVG, for papers)",
    )
    val.add_argument("--series", action="store_true", help="write data/*.npz, the runs' series")
    val.add_argument(
        "--cache",
        type=folder,
        help="where finished runs are kept and reused (default: .wingman-cache beside --out)",
    )
    val.add_argument("--fresh", action="store_true", help="recompute what the cache holds")
    add_wait(val)
    val.set_defaults(func=_cmd_validate)
    for p in (parser, *sub.choices.values()):  # before or after the subcommand alike
        loud = p.add_mutually_exclusive_group()
        given = {} if p is parser else {"default": argparse.SUPPRESS}
        loud.add_argument(
            "-q", "--quiet", action="store_true", help="no progress on stderr", **given
        )
        loud.add_argument(
            "-v", "--verbose", action="store_true", help="every item's progress line", **given
        )
    return parser


class _OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line and exits 2 (the bad-input code)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        """Print ``wingman: error: ...`` (a "did you mean", where ``--help`` is) and exit 2."""
        bad = re.search(r"invalid choice: '(.*?)' \(choose from (.*)\)", message)
        hint = did_you_mean(bad.group(1), re.findall(r"'(.*?)'", bad.group(2))) if bad else ""
        self.exit(2, f"wingman: error: {message}{hint} (see {self.prog} --help)\n")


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
    args.argv = argv
    if args.quiet and args.verbose:  # one before the subcommand, the other after it
        print("wingman: error: -q/--quiet and -v/--verbose exclude each other", file=sys.stderr)
        return 2
    progress.configure(1 - args.quiet + args.verbose)
    if getattr(args, "json", False) and getattr(args, "format", None):
        print(
            "wingman: error: --json (the whole result) and --format (the table) exclude each other",
            file=sys.stderr,
        )
        return 2
    if sys.stdout is None:  # started with stdout closed: nothing it prints could arrive
        print("wingman: error: stdout is closed", file=sys.stderr)
        return 141
    with warnings.catch_warnings(record=not debug) as caught:
        if not debug:
            warnings.simplefilter("always")
        try:
            with interrupts():
                code = args.func(args)
        except BAD_INPUT as exc:
            print(f"wingman: error: {printable(str(exc))}", file=sys.stderr)
            code = 2
        except Interrupted as exc:
            print(f"wingman: interrupted ({exc}){_kept(args, exc)}", file=sys.stderr)
            code = exc.exit_code
        except KeyboardInterrupt:
            print("wingman: interrupted", file=sys.stderr)
            code = 130
        except BrokenPipeError:  # `wingman ... | head`: the reader has what it wanted
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            code = 141
        except Exception as exc:
            if debug:
                traceback.print_exc()
            first = str(exc).splitlines()[0] if str(exc) else ""
            print(
                f"wingman: internal error: {type(exc).__name__}: {printable(first)} "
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


def _kept(args: argparse.Namespace, exc: Interrupted) -> str:
    """What an interrupted command kept, and the command that goes on from there."""
    again = shlex.join(["wingman", *args.argv])
    if args.command == "montecarlo":
        argv = args.argv if "--resume" in args.argv else [*args.argv, "--resume"]
        kept = exc.kept or "no run of this command was stored"
        return f": {printable(kept)}; resume with: {shlex.join(['wingman', *argv])}"
    if args.command == "validate":
        cache = Path(args.cache) if args.cache else Path(args.out).parent / ".wingman-cache"
        return f": finished runs are kept in {cache}; the same command reuses them: {again}"
    if args.command == "margins" and args.out:
        cache = Path(args.out) / MARGIN_RUNS
        return f": finished runs are kept in {cache}; the same command reuses them: {again}"
    if args.command == "margins":
        return ": nothing kept (give --out DIR to keep finished runs across an interrupt)"
    return ""


def console() -> None:
    """Console-script wrapper: exit with :func:`main`'s code."""
    sys.exit(main())


if __name__ == "__main__":
    console()
