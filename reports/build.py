"""Build the HTML report from the validation results (jinja2, autoescaped, offline).

The report reads the summary and the runs' series only, never running a simulation. Output:
``index.html`` (how far the guarantees hold, the claims audit, the theory, Table 4, the delay
margin four ways, the fidelity ladder, predicted against measured, validity maps, beyond the
paper) and one page per scenario and aircraft plant. Images are PNG data URIs, so the pages
open offline; every figure is also written as SVG and PDF under ``figures/`` with a stable name.
"""

from __future__ import annotations

from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import numpy as np
from jinja2 import Environment, PackageLoader, select_autoescape
from wingman.reports import figures
from wingman.reports.numbers import number
from wingman.validation.studies.margins import LIMITS

from wingman.folders import OutputFolder


def page_name(scenario: str, plant: str) -> str:
    """File name of a scenario/plant page (safe for any scenario name)."""
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in f"{scenario}-{plant}")
    return f"{safe}.html"


def short(value: Any) -> str:
    """Compact text for a number: 4 significant digits, lists joined, None as a dash."""
    if value is None:
        return "-"
    if isinstance(value, list | tuple):
        return ", ".join(short(v) for v in value)
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _env() -> Environment:
    env = Environment(
        loader=PackageLoader("wingman.reports", "templates"),
        autoescape=select_autoescape(default=True, default_for_string=True),
    )
    env.filters["num"] = number
    env.filters["pct"] = lambda v: "-" if v is None else f"{100 * v:.0f} %"
    env.filters["short"] = short
    return env


PAGE_KINDS = ("run", "beyond", "manoeuvre", "law", "sweep")  # results with a run's series


def key_page(key: tuple) -> str:
    """File name of the page of one result (``run/paper/c172p`` -> ``paper-c172p.html``)."""
    return (
        page_name(*(str(k) for k in key[1:3]))
        if len(key) == 3 and key[0] == "run"
        else (page_name(key[0], "-".join(str(k) for k in key[1:])))
    )


def key_label(key: tuple) -> tuple[str, str, str]:
    """``(scenario, plant, variant)`` of a result key, for the page title and the index."""
    kind = key[0]
    if kind == "run":
        return str(key[1]), str(key[2]), ""
    if kind == "sweep":
        return "paper", str(key[2]), f"coupling gain a = {key[1]}"
    if kind == "law":
        return str(key[2]), str(key[3]), f"law {key[1]}"
    return str(key[1]), str(key[2]), f"observers: {key[3]}".replace("_", " ")


def reproduce_command(scenario: str, plant: str, variant_set: dict | None = None) -> str:
    """The command that reruns one page's run alone."""
    kind, _, aircraft = plant.rpartition(":")
    sets = "".join(f" --set {k}={v}" for k, v in (variant_set or {}).items())
    if plant == "ideal":
        return f"wingman ideal {scenario}{sets} --json"
    return (
        f"wingman fly {scenario} --aircraft {aircraft or plant}"
        + (f" --plant {kind}" if kind else "")
        + f"{sets} --json"
    )


def _scenario_page(out: Path, key: tuple, res: dict, info: dict) -> dict:
    """Draw and write the page of one run (any plant, any study); its index entry."""
    name, plant, variant = key_label(key)
    flown = res["series"]
    twin = res.get("ideal_series")
    ideal_page = twin is None  # a run on the ideal model: no twin beside it
    twin, jsb = (flown, None) if ideal_page else (twin, flown)
    fname = key_page(key)
    folder, tag = out / "figures", fname.removesuffix(".html")
    fmt = info.get("formats", ("svg",))
    title = f"{name}{f' ({variant})' if variant else ''}"
    versus = "" if ideal_page else f", ideal vs {plant}"
    drawn = {
        "xy": figures.trajectories(twin, jsb, f"{title}: x-y{versus}"),
        "3d": figures.trajectories_3d(twin, jsb, f"{title}: 3-D"),
        "states": figures.states(twin, jsb, f"{title}: states{versus}"),
        "errors": figures.error_norms(twin, jsb, f"{title}: position errors"),
    }
    figs = [figures.embed(f, f"{tag}-{k}", folder, fmt) for k, f in drawn.items()]
    if np.ptp(twin["tau_s"]) > 0:
        fig = figures.delay_profile(twin, f"{title}: random delay")
        figs.append(figures.embed(fig, f"{tag}-delay", folder, fmt))
    if jsb is not None and "u_mps2" in jsb:
        fig = figures.acceleration_tracking(jsb, f"{title}, {plant}: UAV1 acceleration")
        figs.append(figures.embed(fig, f"{tag}-accel", folder, fmt))
        fig = figures.envelope(jsb, f"{title}, {plant}: inner-loop envelope")
        figs.append(figures.embed(fig, f"{tag}-envelope", folder, fmt))
    html = (
        _env()
        .get_template("scenario.html.j2")
        .render(
            scenario=name,
            aircraft=plant,
            variant=variant,
            run=res["summary"],
            ideal=None if ideal_page else res["ideal_summary"],
            figures=figs,
            footer=info["footer"],
            scenario_hash=info["scenario_hashes"].get(name),
            seed=info["seeds"].get(name),
            reproduce=reproduce_command(name, plant, info.get("sets", {}).get(key)),
        )
    )
    OutputFolder(out).write_text(fname, html)
    run = res["summary"]
    crit = run.get("criterion") or {}
    return {
        "key": "/".join(map(str, key)),
        "scenario": name,
        "name": run.get("name", name),
        "aircraft": plant,
        "variant": variant,
        "file": fname,
        "status": run["status"],
        "verdict": crit.get("verdict"),
        "residual": crit.get("residual_max_m"),
    }


def _front_figures(
    summary: dict[str, Any], results: dict, vset, out: Path, formats: tuple[str, ...]
) -> list[str]:
    """The index page's figures (SVG under figures/, PDF too with ``"pdf"``)."""
    folder = out / "figures"
    plants = ["ideal", *vset.aircraft]
    front = []

    def add(fig, name: str) -> None:
        front.append(figures.embed(fig, name, folder, formats))

    dm = summary["delay_margins"]
    bars = {
        "LMI (Jensen)": dm["lmi_max_tau_s"],
        "LMI (Wirtinger)": dm["lmi_wirtinger_max_tau_s"],
        "exact, continuous": dm["exact_delay_margin_s"],
        "exact, as sampled": dm["discrete_delay_margin_s"],
    }
    for plant, f in dm.get("figures", {}).items():
        b = f.get("boundary") or {}
        if b.get("held_up_to") is not None:
            bars[f"stability boundary, {plant}"] = b["critical"] or b["held_up_to"]
    add(
        figures.margins(bars, "Delay margin four ways, and the stability boundaries"),
        "delay-margins",
    )
    obs_ideal = results.get(("run", "observer-zero", "ideal"))
    if obs_ideal is not None:
        first = next(
            (
                results[("run", "observer-zero", ac)]
                for ac in vset.aircraft
                if ("run", "observer-zero", ac) in results
            ),
            None,
        )
        add(
            figures.observer(
                obs_ideal["series"],
                None if first is None else first["series"],
                "Fig. 11: observers started at zero",
            ),
            "fig11-observer",
        )
    for plant in plants:
        by_gain = {
            key[1]: res["series"]
            for key, res in results.items()
            if key[0] == "sweep" and key[2] == plant
        }
        if by_gain:
            add(
                figures.coupling_sweep(by_gain, f"Figs 12-13, {plant}: coupling gain"),
                f"fig12-13-coupling-{plant}",
            )
    for plant in plants:
        variants = {
            "tau = 0.2 s (paper)": "paper",
            "tau = 0": "no-delay",
            "delay-unaware, tau = 0.2 s": "delay-unaware",
        }
        by_label = {
            label: results[("run", name, plant)]["series"]
            for label, name in variants.items()
            if ("run", name, plant) in results
        }
        if len(by_label) > 1:
            add(
                figures.delay_comparison(by_label, f"Figs 14-15, {plant}: delays"),
                f"fig14-15-delays-{plant}",
            )
    return front


def _analysis_figures(
    summary: dict[str, Any], out: Path, labels: dict[str, str], formats: tuple[str, ...]
) -> dict:
    """The ladder, validity maps and bandwidth figures, by section."""
    folder = out / "figures"
    figs: dict[str, list[str]] = {
        "ladder": [],
        "maps": [],
        "bandwidth": [],
        "beyond": [],
        "manoeuvres": [],
        "delay": [],
        "tolerance": [],
    }
    tol = (summary.get("tolerance") or {}).get("m", 1.0)
    dm = summary["delay_margins"]
    if dm.get("figures"):
        fig = figures.limit_cycle(dm["figures"], tol, "Residual against delay (limit cycles)")
        figs["delay"].append(figures.embed(fig, "limit-cycle", folder, formats))
    if any(r.get("by_tolerance") for r in summary["margins"]):
        units = {axis: unit for axis, (_, _, unit) in LIMITS.items()}
        fig = figures.tolerance_curves(
            summary["margins"], tol, "Margins against the tolerance", units
        )
        figs["tolerance"].append(figures.embed(fig, "tolerance-curves", folder, formats))
    for key, variants, title in (
        (
            "beyond_the_paper",
            {"instant": "paper's observers", "delayed": "observers through the network"},
            "Beyond the paper",
        ),
        (
            "manoeuvres",
            {"constant_velocity": "constant-velocity observers", "manoeuvre": "told the plan"},
            "Leader manoeuvres",
        ),
    ):
        if summary.get(key):
            name = "beyond" if key == "beyond_the_paper" else key
            tol = (summary.get("tolerance") or {}).get("m")
            fig = figures.error_bars(summary[key], variants, title, tol)
            figs[name].append(figures.embed(fig, name, folder, formats))
    if summary["gap_decomposition"]:
        figs["ladder"].append(
            figures.embed(
                figures.ladder(summary["gap_decomposition"], labels, "Fidelity ladder"),
                "ladder",
                folder,
                formats,
            )
        )
    delays = {
        "exact margin (ideal)": dm["exact_delay_margin_s"],
        "LMI (Wirtinger)": dm["lmi_wirtinger_max_tau_s"],
    }
    maps = summary["validity_maps"]
    for plant in dict.fromkeys((r["aircraft"] or "ideal") for r in maps):
        for axis in ("gust", "initial-error"):
            rows = [r for r in maps if (r["aircraft"] or "ideal") == plant and r["axis"] == axis]
            if rows:
                figs["maps"].append(
                    figures.embed(
                        figures.validity_map(rows, axis, plant, delays, f"Validity map, {axis}"),
                        f"map-{axis}-{plant}",
                        folder,
                        formats,
                    )
                )
    if summary["bandwidth_sweep"]:
        figs["bandwidth"].append(
            figures.embed(
                figures.bandwidth(
                    summary["bandwidth_sweep"], "Inner-loop bandwidth against the delay margin"
                ),
                "bandwidth",
                folder,
                formats,
            )
        )
    return figs


def headline(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """How far the guarantees hold: one row per axis, one column per plant, theory beside."""
    theory = summary["delay_margins"]
    rows: dict[str, dict[str, Any]] = {}
    for r in summary["margins"]:
        label = r["axis"] + (f" {r['direction']}" if r["direction"] else "")
        plant = r["aircraft"] or "ideal"
        if r["plant"] == "pointmass":
            plant = f"pointmass:{plant}"
        row = rows.setdefault(label, {"axis": label, "cells": {}, "theory": None})
        row["cells"][plant] = r
        if r["axis"] == "stability":
            row["theory"] = (
                f"exact {theory['exact_delay_margin_s']:.3g} s, sampled "
                f"{theory['discrete_delay_margin_s']:.3g} s, LMI "
                f"{theory['lmi_wirtinger_max_tau_s']:.3g} s"
            )
    return list(rows.values())


VARIANT_KEYS = {  # the scenario key each study's variant sets (its page's reproduce command)
    "beyond": "network.observer_messages",
    "manoeuvre": "observer.leader_model",
    "law": "controller.law",
    "sweep": "controller.coupling_gain",
}
CLAIM_RUNS = {  # the run each audit claim reads, per plant (a cell links to its page)
    "convergence": "paper",
    "delay_aware": "delay-unaware",
    "gust": "gust",
    "gust_wind": "gust",
    "gust_formed": "gust-formed",
    "random_delay": "random-delay",
    "turbulence": "turbulence",
}


def _variant_set(key: tuple) -> dict:
    kind = key[0]
    if kind not in VARIANT_KEYS:
        return {}
    value = {"beyond": key[-1], "manoeuvre": key[-1], "law": key[1], "sweep": key[1]}[kind]
    return {VARIANT_KEYS[kind]: value}


def audit_links(summary: dict[str, Any], files: dict[str, str]) -> dict[str, dict[str, str]]:
    """Per audit claim and plant, the page of the run the cell reads (when there is one)."""
    out: dict[str, dict[str, str]] = {}
    for row in summary["audit"]:
        name = CLAIM_RUNS.get(row["claim"])
        if name is None or row.get("law"):
            continue
        for p in row["cells"]:
            scenario = "gust-wind" if row["claim"] == "gust_wind" and p == "ideal" else name
            f = files.get(f"run/{scenario}/{p}")
            if f:
                out.setdefault(row["claim"], {})[p] = f
    return out


def overview(summary: dict[str, Any], plants: list[str]) -> list[str]:
    """What holds and what does not, one line per claim (the top of the report)."""
    lines = []
    for row in summary["audit"]:
        if row.get("law"):
            continue
        by: dict[str, list[str]] = {}
        for p in plants:
            by.setdefault(row["cells"][p]["verdict"], []).append(p)
        by.pop("not testable", None)
        if by:
            parts = "; ".join(f"{v} on {', '.join(ps)}" for v, ps in by.items())
            lines.append(f"{row['claim'].replace('_', ' ')}: {parts}.")
    figs = (summary.get("delay_margins") or {}).get("figures") or {}
    bounds = [
        f"{p} {b['boundary']['held_up_to']:.3g} s"
        for p, b in figs.items()
        if (b.get("boundary") or {}).get("held_up_to") is not None
    ]
    if bounds:
        dm = summary["delay_margins"]
        lines.append(
            f"Small errors stay stable up to (the stability boundary): {', '.join(bounds)}; the "
            f"ideal loop's sampled exact margin is {dm['discrete_delay_margin_s']:.4g} s, the "
            f"paper's LMI certifies {dm['lmi_max_tau_s']:.4g} s."
        )
    return lines


def build_report(
    out: Path,
    summary: dict[str, Any],
    results: dict,
    vset,
    pool: Executor | None = None,
    formats: tuple[str, ...] = ("svg",),
) -> Path:
    """Write ``index.html`` and a page per run under ``out``; returns the index path.

    Every run with a series (the scenarios, beyond the paper, manoeuvres, laws, the coupling
    sweep) gets a page; figures are SVG files under ``figures/`` (and PDF with ``"pdf"`` in
    ``formats``). With a process ``pool`` the pages are drawn on it while this process draws
    the index; without one, everything is drawn here.
    """
    OutputFolder(out).folder("figures")  # a real subfolder: never a link leaving ``out``
    keys = ("wingman_version", "jsbsim_version", "command", "environment")
    footer = {k: summary.get(k) for k in keys}
    info = {k: summary[k] for k in ("scenario_hashes", "seeds")} | {"footer": footer}
    info["formats"] = formats
    paged = [k for k, res in results.items() if k[0] in PAGE_KINDS and "series" in res]
    info["sets"] = {k: _variant_set(k) for k in paged}
    jobs = [(out, key, results[key], info) for key in paged]
    labels = summary.get("ladder_labels", {})
    if pool is None:
        pages = [_scenario_page(*job) for job in jobs]
        front = _front_figures(summary, results, vset, out, formats)
    else:
        futures = [pool.submit(_scenario_page, *job) for job in jobs]
        front = _front_figures(summary, results, vset, out, formats)
        pages = [f.result() for f in futures]
    analysis = _analysis_figures(summary, out, labels, formats)
    files = {p["key"]: p["file"] for p in pages}
    plants = ["ideal", *vset.aircraft]
    html = (
        _env()
        .get_template("index.html.j2")
        .render(
            summary=summary,
            plants=plants,
            pages=sorted(pages, key=lambda p: (p["scenario"], p["variant"], p["aircraft"])),
            files=files,
            links=audit_links(summary, files),
            overview=overview(summary, plants),
            figures=front,
            analysis=analysis,
            headline=headline(summary),
            labels=labels,
            footer=footer,
        )
    )
    return OutputFolder(out).write_text("index.html", html)
