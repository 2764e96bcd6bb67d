"""Build the HTML report from the validation results (jinja2, autoescaped, offline).

The report reads runs and metrics only. Output: ``index.html`` (claims audit, Table 4, delay
margins, coupling sweep, gap decomposition, observer) and one page per scenario and aircraft.
Images are PNG data URIs, so the pages open offline with no fetch.
"""

from __future__ import annotations

import itertools
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import numpy as np
from jinja2 import Environment, PackageLoader, select_autoescape

from reports import figures

VERDICT_CLASS = {
    "holds": "ok",
    "holds with margin eroded": "warn",
    "fails": "bad",
    "not testable": "na",
}


def page_name(scenario: str, aircraft: str) -> str:
    """File name of a scenario/aircraft page (safe for any scenario name)."""
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in f"{scenario}-{aircraft}")
    return f"{safe}.html"


def short(value: Any) -> str:
    """Compact text for an audit cell: numbers to 4 digits, margins as their observed value."""
    if value is None:
        return "-"
    if isinstance(value, dict):
        if value.get("observed_margin_s") is not None:
            return f"observed {value['observed_margin_s']:.3g} s"
        return f"observed >= {value.get('at_least_s', 0):.3g} s" if value else "-"
    if isinstance(value, list | tuple):
        return ", ".join(short(v) for v in value)
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _env() -> Environment:
    env = Environment(
        loader=PackageLoader("reports", "templates"),
        autoescape=select_autoescape(default=True, default_for_string=True),
    )
    env.filters["num"] = lambda v, d=3: (
        "-" if v is None else (f"{v:.{d}g}" if isinstance(v, float) else str(v))
    )
    env.filters["short"] = short
    env.globals["verdict_class"] = VERDICT_CLASS
    return env


def _gap_rows(results: dict, aircraft: tuple[str, ...], scenarios: tuple[str, ...]) -> list:
    rows = []
    for name in scenarios:
        for ac in aircraft:
            res = results.get(("fly", name, ac))
            if res is None:
                continue
            gap = {k: sum(v.values()) for k, v in res["summary"]["gap_iae"].items()}
            chain = ("ideal", "ideal_limited", "ideal_limited_lag", "jsbsim")
            total = gap["jsbsim"] - gap["ideal"]
            shares = [
                None if abs(total) < 1e-9 else (gap[b] - gap[a]) / total
                for a, b in itertools.pairwise(chain)
            ]
            rows.append(
                {
                    "scenario": name,
                    "aircraft": ac,
                    **gap,
                    **dict(zip(("saturation", "lag", "rest"), shares, strict=True)),
                    "status": res["summary"]["status"],
                }
            )
    return rows


def _scenario_page(
    out: Path, name: str, ac: str, res: dict, ideal: dict | None, info: dict
) -> dict:
    """Draw and write the page of one scenario flown on one aircraft; returns its index entry."""
    jsb, twin = res["series"], res["ideal_series"]
    figs = [
        figures.trajectories(twin, jsb, f"{name}: x-y, ideal vs JSBSim {ac}"),
        figures.trajectories_3d(twin, jsb, f"{name}: 3-D trajectories"),
        figures.states(twin, jsb, f"{name}: states, ideal vs JSBSim {ac}"),
        figures.error_norms(twin, jsb, f"{name}: position errors"),
    ]
    if np.ptp(twin["tau_s"]) > 0:
        figs.append(figures.delay_profile(twin, f"{name}: random delay"))
    if "u_mps2" in jsb:
        figs.append(figures.acceleration_tracking(jsb, f"{name}, {ac}: UAV1 acceleration"))
        figs.append(figures.envelope(jsb, f"{name}, {ac}: inner-loop envelope"))
    fname = page_name(name, ac)
    template = _env().get_template("scenario.html.j2")
    html = template.render(
        scenario=name,
        aircraft=ac,
        run=res["summary"],
        ideal=res["ideal_summary"],
        ideal_alone=ideal,
        figures=figs,
        footer=info["footer"],
        scenario_hash=info["scenario_hashes"].get(name),
        seed=info["seeds"].get(name),
        reproduce=f"wingman fly {name} --aircraft {ac} --json",
    )
    (out / fname).write_text(html)
    run = res["summary"]
    return {
        "scenario": name,
        "name": run["name"],
        "aircraft": ac,
        "file": fname,
        "status": run["status"],
    }


def _front_figures(summary: dict[str, Any], results: dict, vset) -> list[str]:
    """The index page's figures: delay margins, observer, coupling sweep, delay variants."""
    plants = ["ideal", *vset.aircraft]
    front = []
    obs_ideal = results.get(("ideal", "observer-zero"))
    if obs_ideal is not None:
        first = next(
            (
                results[("fly", "observer-zero", ac)]
                for ac in vset.aircraft
                if ("fly", "observer-zero", ac) in results
            ),
            None,
        )
        front.append(
            figures.observer(
                obs_ideal["series"],
                None if first is None else first["series"],
                "Fig. 11: observers started at zero",
            )
        )
    for plant in plants:
        by_gain = {
            key[1]: res["series"]
            for key, res in results.items()
            if key[0] == "sweep" and key[2] == plant
        }
        if by_gain:
            front.append(figures.coupling_sweep(by_gain, f"Figs 12-13, {plant}: coupling gain"))
    for plant in plants:
        variants = {
            "tau = 0.2 s (paper)": "paper",
            "tau = 0": "no-delay",
            "delay-unaware, tau = 0.2 s": "delay-unaware",
        }
        by_label = {}
        for label, name in variants.items():
            key = ("ideal", name) if plant == "ideal" else ("fly", name, plant)
            if key in results:
                by_label[label] = results[key]["series"]
        if len(by_label) > 1:
            front.append(figures.delay_comparison(by_label, f"Figs 14-15, {plant}: delays"))
    dm = summary["delay_margins"]
    bars = {"LMI-certified": dm["lmi_max_tau_s"], "exact (ideal)": dm["exact_delay_margin_s"]}
    for plant, obs in dm["observed"].items():
        if obs is not None:
            bars[f"observed {plant}"] = obs.get("observed_margin_s") or obs.get("at_least_s")
    front.insert(0, figures.margins(bars, "Delay margin three ways"))
    return front


def build_report(
    out: Path, summary: dict[str, Any], results: dict, vset, pool: Executor | None = None
) -> Path:
    """Write ``index.html`` and the per-scenario pages under ``out``; returns the index path.

    With a process ``pool`` the scenario pages are drawn on it while this process draws the
    index (matplotlib takes about 0.35 s a figure, and the full validation set has about 160);
    without one, everything is drawn here.
    """
    footer = {k: summary[k] for k in ("wingman_version", "jsbsim_version", "command")}
    info = {k: summary[k] for k in ("scenario_hashes", "seeds")} | {"footer": footer}
    jobs = [
        (out, name, ac, results[("fly", name, ac)], ideal.get("summary"), info)
        for name in vset.scenarios
        for ideal in [results.get(("ideal", name), {})]
        for ac in vset.aircraft
        if ("fly", name, ac) in results
    ]
    if pool is None:
        pages = [_scenario_page(*job) for job in jobs]
        front = _front_figures(summary, results, vset)
    else:
        futures = [pool.submit(_scenario_page, *job) for job in jobs]
        front = _front_figures(summary, results, vset)
        pages = [f.result() for f in futures]
    template = _env().get_template("index.html.j2")
    html = template.render(
        summary=summary,
        plants=["ideal", *vset.aircraft],
        pages=pages,
        figures=front,
        footer=footer,
        gap=_gap_rows(results, vset.aircraft, vset.scenarios),
    )
    index = out / "index.html"
    index.write_text(html)
    return index
