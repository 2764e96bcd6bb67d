"""``summary.html`` of a Monte Carlo batch: distributions, failure probability, worst runs."""

from __future__ import annotations

import itertools
import json
import shlex
from pathlib import Path

import numpy as np
import pandas as pd
from jinja2 import Environment, PackageLoader, select_autoescape
from wingman.reports.figures import COLORS, _new, to_data_uri

from wingman.folders import OutputFolder


def _hist(df, column: str, label: str) -> str | None:
    if df[column].dropna().empty:
        return None
    fig, ax = _new((6.4, 3.4))
    for i, (plant, group) in enumerate(df.groupby(["plant", "aircraft"])):
        vals = np.sort(group[column].dropna().to_numpy())
        if vals.size:
            ax.step(
                vals,
                np.arange(1, vals.size + 1) / vals.size,
                where="post",
                color=COLORS[i % len(COLORS)],
                label=" ".join(p for p in plant if p),
            )
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_xlabel(label)
    ax.set_ylabel("fraction of runs (CDF)")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    return to_data_uri(fig)


def _scatter(df) -> str | None:
    ideal = df[df.plant == "ideal"].set_index("sample")["final_error_m"]
    jsb = df[df.plant == "jsbsim"]
    if ideal.empty or jsb.empty:
        return None
    fig, ax = _new((5.0, 4.2))
    for i, (ac, group) in enumerate(jsb.groupby("aircraft")):
        g = group.set_index("sample")
        common = g.index.intersection(ideal.index)
        ax.scatter(
            ideal[common],
            g.loc[common, "final_error_m"],
            s=10,
            color=COLORS[i % len(COLORS)],
            label=ac,
        )
    ax.set_xscale("symlog", linthresh=1e-3)
    ax.set_yscale("symlog", linthresh=1e-1)
    ax.set_xlabel("final error, ideal (m)")
    ax.set_ylabel("final error, JSBSim (m)")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    return to_data_uri(fig)


def _failure_curve(df, column: str, wilson) -> str | None:
    values = df[column].dropna()
    if values.empty:
        return None
    fig, ax = _new((6.4, 3.4))
    edges = np.unique(np.quantile(values, np.linspace(0, 1, 9)))
    if edges.size == 1:  # a single value (or one sample): one bin around it
        edges = np.array([edges[0], edges[0]])
    for i, (plant, group) in enumerate(df.groupby(["plant", "aircraft"])):
        xs, ps, lo, hi = [], [], [], []
        for a, b in itertools.pairwise(edges):
            sel = group[(group[column] >= a) & (group[column] <= b)]
            if len(sel):
                fails = int((~sel["held"].astype(bool)).sum())
                low, high = wilson(fails, len(sel))
                xs.append(0.5 * (a + b))
                ps.append(fails / len(sel))
                # the interval holds the estimate; round-off must not give a negative bar
                lo.append(max(0.0, ps[-1] - low))
                hi.append(max(0.0, high - ps[-1]))
        ax.errorbar(
            xs,
            ps,
            yerr=[lo, hi],
            marker="o",
            capsize=3,
            color=COLORS[i % len(COLORS)],
            label=" ".join(p for p in plant if p),
        )
    ax.set_xlabel(column.removeprefix("in."))
    ax.set_ylabel("P(formation not held)")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    return to_data_uri(fig)


def reproduce_command(base: str, kind: str, aircraft: str, overrides: dict) -> str:
    """The command that reruns one sample alone, on its plant (``ideal``, JSBSim, point mass).

    ``kind`` is the plant as a row stores it (``ideal``, ``jsbsim``, ``pointmass``); every
    value is quoted for a POSIX shell.
    """
    sets = " ".join(
        f"--set {shlex.quote(f'{k}={json.dumps(v)}')}" for k, v in sorted(overrides.items())
    )
    if kind == "ideal":
        return f"wingman ideal {shlex.quote(base)} {sets} --json"
    plant = "" if kind == "jsbsim" else f" --plant {shlex.quote(kind)}"
    return (
        f"wingman fly {shlex.quote(base)} --aircraft {shlex.quote(aircraft)}{plant} {sets} --json"
    )


def build_summary(
    out: Path | OutputFolder, spec, df, wilson, overrides_of, footer: dict, criterion: str = ""
) -> Path:
    """Write ``out/summary.html`` for a batch (``df`` from :func:`read_results`).

    ``criterion`` is the sentence that says what "held" means (printed on the page).
    """
    metric_cols = ["final_error_m", "iae_x", "iae_y", "iae_z", "sample", "plant", "aircraft"]
    df = df.reindex(columns=[*df.columns, *(c for c in metric_cols if c not in df)])
    if "held" not in df:
        df = df.assign(held=False, status="error")
    numeric = ["final_error_m", "iae_x", "iae_y", "iae_z"]
    df[numeric] = df[numeric].apply(pd.to_numeric, errors="coerce")
    figs = [_hist(df, "final_error_m", "final position error (m)")]
    df = df.assign(iae_total=df[["iae_x", "iae_y", "iae_z"]].sum(axis=1, min_count=3))
    figs.append(_hist(df, "iae_total", "IAE x + y + z (m s)"))
    scatter = _scatter(df)
    if scatter:
        figs.append(scatter)
    for v in spec.vary:
        col = f"in.{v.key}"
        if col in df and pd.api.types.is_numeric_dtype(df[col]):
            figs.append(_failure_curve(df, col, wilson))
    figs = [f for f in figs if f is not None]
    worst = df.sort_values("final_error_m", ascending=False, na_position="first").head(10)
    rows = []
    for r in worst.to_dict("records"):
        command = reproduce_command(
            spec.base, r["plant"], r["aircraft"] or "", overrides_of(int(r["sample"]))
        )
        rows.append({**r, "command": command})
    counts = []
    for (plant, ac), g in df.groupby(["plant", "aircraft"]):
        fails = int((~g["held"].astype(bool)).sum())
        lo, hi = wilson(fails, len(g))
        counts.append(
            {
                "plant": plant,
                "aircraft": ac,
                "n": len(g),
                "not_held": fails,
                "lo": lo,
                "hi": hi,
                "failed": int((g["status"] != "ok").sum()),
            }
        )
    env = Environment(
        loader=PackageLoader("wingman.reports", "templates"),
        autoescape=select_autoescape(default=True, default_for_string=True),
    )
    html = env.get_template("montecarlo.html.j2").render(
        spec=spec, figures=figs, worst=rows, counts=counts, footer=footer, criterion=criterion
    )
    folder = out if isinstance(out, OutputFolder) else OutputFolder(out)
    return folder.write_text("summary.html", html)
