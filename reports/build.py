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
    env.filters["num"] = lambda v, d=3: (
        "-" if v is None else (f"{v:.{d}g}" if isinstance(v, float) else str(v))
    )
    env.filters["pct"] = lambda v: "-" if v is None else f"{100 * v:.0f} %"
    env.filters["short"] = short
    return env


def _scenario_page(out: Path, name: str, plant: str, res: dict, info: dict) -> dict:
    """Draw and write the page of one scenario flown on one aircraft plant; its index entry."""
    jsb, twin = res["series"], res["ideal_series"]
    folder, tag = out / "figures", "".join(c if c.isalnum() else "-" for c in f"{name}-{plant}")
    figs = [
        figures.embed(
            figures.trajectories(twin, jsb, f"{name}: x-y, ideal vs {plant}"), f"{tag}-xy", folder
        ),
        figures.embed(
            figures.trajectories_3d(twin, jsb, f"{name}: 3-D trajectories"), f"{tag}-3d", folder
        ),
        figures.embed(
            figures.states(twin, jsb, f"{name}: states, ideal vs {plant}"), f"{tag}-states", folder
        ),
        figures.embed(
            figures.error_norms(twin, jsb, f"{name}: position errors"), f"{tag}-errors", folder
        ),
    ]
    if np.ptp(twin["tau_s"]) > 0:
        figs.append(
            figures.embed(
                figures.delay_profile(twin, f"{name}: random delay"), f"{tag}-delay", folder
            )
        )
    if "u_mps2" in jsb:
        figs.append(
            figures.embed(
                figures.acceleration_tracking(jsb, f"{name}, {plant}: UAV1 acceleration"),
                f"{tag}-accel",
                folder,
            )
        )
        figs.append(
            figures.embed(
                figures.envelope(jsb, f"{name}, {plant}: inner-loop envelope"),
                f"{tag}-envelope",
                folder,
            )
        )
    fname = page_name(name, plant)
    kind, _, aircraft = plant.rpartition(":")
    reproduce = (
        f"wingman fly {name} --aircraft {aircraft or plant}"
        + (f" --plant {kind}" if kind else "")
        + " --json"
    )
    html = (
        _env()
        .get_template("scenario.html.j2")
        .render(
            scenario=name,
            aircraft=plant,
            run=res["summary"],
            ideal=res["ideal_summary"],
            figures=figs,
            footer=info["footer"],
            scenario_hash=info["scenario_hashes"].get(name),
            seed=info["seeds"].get(name),
            reproduce=reproduce,
        )
    )
    (out / fname).write_text(html)
    run = res["summary"]
    return {
        "scenario": name,
        "name": run["name"],
        "aircraft": plant,
        "file": fname,
        "status": run["status"],
        "verdict": (run.get("criterion") or {}).get("verdict"),
    }


def _front_figures(summary: dict[str, Any], results: dict, vset, out: Path) -> list[str]:
    """The index page's figures (each also as SVG and PDF under figures/)."""
    folder = out / "figures"
    plants = ["ideal", *vset.aircraft]
    front = []

    def add(fig, name: str) -> None:
        front.append(figures.embed(fig, name, folder))

    dm = summary["delay_margins"]
    bars = {
        "LMI (Jensen)": dm["lmi_max_tau_s"],
        "LMI (Wirtinger)": dm["lmi_wirtinger_max_tau_s"],
        "exact, continuous": dm["exact_delay_margin_s"],
        "exact, as sampled": dm["discrete_delay_margin_s"],
    }
    for plant, row in dm["observed"].items():
        bars[f"observed {plant}"] = (
            row["critical"] if row["critical"] is not None else row["held_up_to"]
        )
    add(figures.margins(bars, "Delay margin four ways, and observed"), "delay-margins")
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


def _analysis_figures(summary: dict[str, Any], out: Path, labels: dict[str, str]) -> dict:
    """The ladder, validity maps and bandwidth figures, by section."""
    folder = out / "figures"
    figs: dict[str, list[str]] = {
        "ladder": [],
        "maps": [],
        "bandwidth": [],
        "beyond": [],
        "manoeuvres": [],
    }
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
            figs[name].append(figures.embed(fig, name, folder))
    if summary["gap_decomposition"]:
        figs["ladder"].append(
            figures.embed(
                figures.ladder(summary["gap_decomposition"], labels, "Fidelity ladder"),
                "ladder",
                folder,
            )
        )
    dm = summary["delay_margins"]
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
        if r["axis"] == "delay":
            row["theory"] = (
                f"exact {theory['exact_delay_margin_s']:.3g} s, sampled "
                f"{theory['discrete_delay_margin_s']:.3g} s, LMI "
                f"{theory['lmi_wirtinger_max_tau_s']:.3g} s"
            )
    return list(rows.values())


def build_report(
    out: Path, summary: dict[str, Any], results: dict, vset, pool: Executor | None = None
) -> Path:
    """Write ``index.html`` and the per-scenario pages under ``out``; returns the index path.

    With a process ``pool`` the scenario pages are drawn on it while this process draws the
    index (matplotlib takes about 0.35 s a figure); without one, everything is drawn here.
    """
    footer = {k: summary[k] for k in ("wingman_version", "jsbsim_version", "command")}
    info = {k: summary[k] for k in ("scenario_hashes", "seeds")} | {"footer": footer}
    jobs = [
        (out, key[1], key[2], res, info)
        for key, res in results.items()
        if key[0] == "run" and key[2] != "ideal" and key[1] in vset.scenarios
    ]
    labels = summary.get("ladder_labels", {})
    if pool is None:
        pages = [_scenario_page(*job) for job in jobs]
        front = _front_figures(summary, results, vset, out)
    else:
        futures = [pool.submit(_scenario_page, *job) for job in jobs]
        front = _front_figures(summary, results, vset, out)
        pages = [f.result() for f in futures]
    analysis = _analysis_figures(summary, out, labels)
    html = (
        _env()
        .get_template("index.html.j2")
        .render(
            summary=summary,
            plants=["ideal", *vset.aircraft],
            pages=sorted(pages, key=lambda p: (p["scenario"], p["aircraft"])),
            figures=front,
            analysis=analysis,
            headline=headline(summary),
            labels=labels,
            footer=footer,
        )
    )
    index = out / "index.html"
    index.write_text(html)
    return index
