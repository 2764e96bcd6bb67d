"""Figures of the report (matplotlib, Agg): SVG files the pages show (PDF on request).

Each function takes the decimated series of :mod:`validation.studies.validate` (dicts of arrays) and
draws both plants on the same axes where both exist. Axes are labelled with units.
"""

from __future__ import annotations

import base64
import io
import re
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axis import Axis
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.ticker import LogFormatter
from matplotlib.transforms import Bbox

from wingman.folders import OutputFolder

COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")
# The pages' SVG: a line's vertex closer than this to the simplified line is dropped (the
# default is 1/9); 0.5 pt is a third of a line's width, and a third of a run figure's size
SVG_SIMPLIFY_PT = 0.5
# A long line keeps, in every slice of its axes this wide, only its lowest and highest vertex
# (in the order they come): at the line's own width, what is drawn does not change
THIN_BIN_PT = 1.0
_PATH_DATA = re.compile(rb' d="([^"]*)"')
_INDENT = re.compile(rb"\n +")
_NO_ROTATION = re.compile(rb' transform="rotate\(-?0 [-\d.e]+ [-\d.e]+\)"')
# The pages' SVG names the font the figure was measured with and a fallback, not matplotlib's
# eleven-font list that every text repeats (an eighth of a report's figures)
SVG_FONTS = ["DejaVu Sans", "Arial", "Helvetica"]
# The pages show every figure at one scale, so that a 10-pt label is 16 px in each (the text's
# size), the widest figures (9.6 in) filling the page's column; stretched to the column, a
# cropped 3-D figure's labels were twice a state figure's
PAGE_PX_PER_PT = 1.6
_SVG_SIZE = re.compile(rb'<svg ([^>]*?)width="([\d.]+)pt" height="([\d.]+)pt"')
_DECIMAL = re.compile(rb"-?\d+\.\d+")


def _new(figsize: tuple[float, float], *grid, **kwargs):
    """A figure with its axes (no pyplot: no global figure state)."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*grid, **kwargs)


class _PlainLog(LogFormatter):
    """Log-axis tick labels as plain numbers (``0.5``, ``10``), where matplotlib puts one."""

    def __call__(self, x: float, pos: int | None = None) -> str:
        return f"{x:g}" if super().__call__(x, pos) else ""


def _literal_text(fig) -> None:
    """Draw every text literally: names from user files may hold ``$``.

    Log axes get plain-number tick labels (``0.1``, ``10``, ``1e+04``): matplotlib's default
    ones are mathtext (``10^{2}`` in dollars), printed raw once parsing is off. The texts that
    exist are set here; the tick labels a draw creates read ``text.parse_math``, which
    :func:`_saved` turns off.
    """
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis, getattr(ax, "zaxis", None)):
            if axis is not None and axis.get_scale() in ("log", "symlog"):
                base = axis.get_transform().base
                axis.set_major_formatter(_PlainLog(base))
                axis.set_minor_formatter(_PlainLog(base, labelOnlyBase=False))
    for text in _texts(fig):
        text.set_parse_math(False)


def _texts(fig) -> list[Text]:
    """The figure's texts without walking every artist: titles, labels, texts, legends, ticks.

    ``fig.findobj(Text)`` walks each tick's lines too (1.1 s of 7.8 s over nine run pages).
    """
    texts: list[Text] = []
    for child in [*fig.get_children(), *(c for ax in fig.axes for c in ax.get_children())]:
        if isinstance(child, Text):
            texts.append(child)
        elif isinstance(child, Legend):
            texts += [*child.get_texts(), child.get_title()]
        elif isinstance(child, Axis):
            texts += [child.label, child.offsetText]
            for tick in [*child.majorTicks, *child.minorTicks]:
                texts += [tick.label1, tick.label2]
    return texts


def _saved(fig, fmt: str, bbox_in: Bbox, rc: dict | None = None) -> bytes:
    """The figure in ``fmt`` within ``bbox_in`` (inches), with every text literal."""
    buf = io.BytesIO()
    with matplotlib.rc_context({**(rc or {}), "text.parse_math": False}):
        fig.savefig(buf, format=fmt, bbox_inches=bbox_in)
    return buf.getvalue()


def _tight_bbox_in(fig) -> Bbox:
    """What ``bbox_inches="tight"`` crops to, measured once for every format.

    ``"tight"`` draws the whole figure once more in each format before it measures; the
    measure alone, on the Agg renderer, is within 2 pt of it (with :func:`_texts`, a page
    takes 19-26 % less time).
    """
    with matplotlib.rc_context({"text.parse_math": False}):
        box = fig.get_tightbbox(FigureCanvasAgg(fig).get_renderer())
    return box.padded(matplotlib.rcParams["savefig.pad_inches"])


def to_data_uri(fig) -> str:
    """Render a figure to a PNG data URI (every text literal, see :func:`_literal_text`)."""
    _literal_text(fig)
    fig.set_dpi(90)
    png = _saved(fig, "png", _tight_bbox_in(fig))
    return "data:image/png;base64," + base64.b64encode(png).decode()


def embed(fig, name: str, folder: Path, formats: tuple[str, ...] = ("svg",)) -> str:
    """Write a figure as ``NAME.svg`` under ``folder`` (and ``NAME.pdf`` with ``"pdf"``).

    Returns the SVG's path relative to the report's pages (``figures/NAME.svg``): the pages
    show the vector figure itself, the PDF is for papers.
    """
    _literal_text(fig)
    out = OutputFolder(folder)  # each file written whole, never through a link
    box = _tight_bbox_in(fig)
    for fmt in [*dict.fromkeys(f for f in formats if f != "svg"), "svg"]:  # the PDF whole
        if fmt == "svg":
            thin_lines(fig)
            # SVG text as text, not glyph outlines: a quarter of every figure's size, and
            # searchable in the page (the PDF keeps its embedded fonts and every vertex)
            svg = {
                "svg.fonttype": "none",
                "path.simplify_threshold": SVG_SIMPLIFY_PT,
                "font.sans-serif": SVG_FONTS,
            }
            out.write_bytes(f"{name}.svg", page_sized(compact_svg(_saved(fig, "svg", box, svg))))
        else:
            out.write_bytes(f"{name}.{fmt}", _saved(fig, fmt, box))
    return f"{folder.name}/{name}.svg"


def thin_lines(fig, bin_pt: float = THIN_BIN_PT) -> None:
    """Keep of every long line only the extremes of each ``bin_pt`` slice of its axes' width.

    Per slice, the lowest and the highest vertex in their order, and the line's ends: the
    envelope is drawn exactly (a turbulence peak stays), a smooth stretch as its chords. Only
    plain lines over a monotonic x on flat axes are thinned (no markers, steps or gaps); the
    series themselves are untouched (``--series``).
    """
    for ax in fig.axes:
        if ax.name != "rectilinear":
            continue
        bins = _slices(ax, bin_pt)
        scale = ax.xaxis.get_transform()
        lo, hi = scale.transform(np.array(ax.get_xlim(), float))
        for line in ax.get_lines():
            x = np.asarray(line.get_xdata(orig=True), float)
            y = np.asarray(line.get_ydata(orig=True), float)
            plain = line.get_marker() in ("None", "", None) and line.get_drawstyle() == "default"
            if len(x) <= 2 * bins + 2 or not plain or hi == lo:
                continue
            if not (np.isfinite(x).all() and np.isfinite(y).all() and (np.diff(x) >= 0).all()):
                continue
            b = np.floor((scale.transform(x) - lo) / (hi - lo) * bins)
            order = np.lexsort((y, b))  # by slice, then by value: each slice's min then max
            ends = np.flatnonzero(np.diff(b[order])) + 1
            firsts, lasts = np.r_[0, ends], np.r_[ends, len(x)] - 1
            keep = np.unique(np.r_[order[firsts], order[lasts], 0, len(x) - 1])
            line.set_data(x[keep], y[keep])


def _slices(ax, bin_pt: float = THIN_BIN_PT) -> int:
    """How many ``bin_pt`` slices the axes' width holds on the page."""
    return max(1, int(ax.get_position().width * ax.figure.get_figwidth() * 72 / bin_pt))


def _hundredth(m: re.Match) -> bytes:
    text = (b"%.2f" % float(m.group(0))).rstrip(b"0").rstrip(b".")
    return b"0" if text in (b"", b"-0") else text


def _compact(m: re.Match) -> bytes:
    d = b" ".join(_DECIMAL.sub(_hundredth, m.group(1)).split())
    return b' d="' + re.sub(rb" ?([MLQCz]) ?", rb"\1", d) + b'"'


def compact_paths(svg: bytes) -> bytes:
    """An SVG's path data to 0.01 pt, on one line: a fifth of a figure's size, nothing seen.

    Matplotlib writes six decimals and a line per vertex.
    """
    return _PATH_DATA.sub(_compact, svg)


def page_sized(svg: bytes, px_per_pt: float = PAGE_PX_PER_PT) -> bytes:
    """The SVG's displayed size in px at ``px_per_pt`` (its drawing, the viewBox, in pt)."""

    def size(m: re.Match) -> bytes:
        w, h = (float(v) * px_per_pt for v in m.group(2, 3))
        return b'<svg %swidth="%.0fpx" height="%.0fpx"' % (m.group(1), w, h)

    return _SVG_SIZE.sub(size, svg, count=1)


def compact_svg(svg: bytes) -> bytes:
    """:func:`compact_paths`, without the indentation and the texts' identity rotations.

    Matplotlib indents every element and gives every text ``rotate(-0 x y)``: together, with
    the short font list, a fifth of a report's figures.
    """
    return _NO_ROTATION.sub(b"", _INDENT.sub(b"\n", compact_paths(svg)))


def clipped_spans(t_s: np.ndarray, clipped: np.ndarray, gap_s: float) -> list[tuple[float, float]]:
    """``(start, width)`` of the intervals in which a command was clipped.

    A clipped sample counts until the next sample; spans closer than ``gap_s`` (what the page
    cannot show apart) are one.
    """
    if not len(t_s) or not clipped.any():
        return []
    ends = np.r_[t_s[1:], t_s[-1] + (t_s[-1] - t_s[-2] if len(t_s) > 1 else 0.0)]
    spans: list[list[float]] = []
    for a, b in zip(t_s[clipped], ends[clipped], strict=True):
        if spans and a - spans[-1][1] < gap_s:
            spans[-1][1] = b
        else:
            spans.append([a, b])
    return [(float(a), float(b - a)) for a, b in spans]


def _both_plants(ax, ideal: dict, jsb: dict | None, series, plot: str = "plot", **kwargs) -> None:
    """One line per follower: ideal solid, JSBSim dashed; ``series(run, i)`` gives ``(x, y)``."""
    draw = getattr(ax, plot)
    for i in range(ideal["p_m"].shape[1]):
        draw(*series(ideal, i), color=COLORS[i % len(COLORS)], label=f"UAV{i + 1} ideal", **kwargs)
        if jsb is not None:
            draw(
                *series(jsb, i),
                "--",
                color=COLORS[i % len(COLORS)],
                label=f"UAV{i + 1} JSBSim",
                **kwargs,
            )


def _finish(ax, xlabel: str, ylabel: str, title: str) -> None:
    """Axis labels, title, a two-column legend and a light grid."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)


def trajectories(ideal: dict, jsb: dict | None, title: str) -> Figure:
    """x-y trajectories (Fig. 8b / 16b analogue): ideal solid, JSBSim dashed, leader black."""
    fig, ax = _new((6.4, 4.2))
    ax.plot(ideal["p0_m"][:, 0], ideal["p0_m"][:, 1], "k-", lw=1.5, label="leader UAV0")
    _both_plants(ax, ideal, jsb, lambda r, i: (r["p_m"][:, i, 0], r["p_m"][:, i, 1]), lw=1.2)
    _finish(ax, "x east (m)", "y north (m)", title)
    # the tracks fill the axes wherever the formation flies: the legend goes beside them
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig


def error_norms(ideal: dict, jsb: dict | None, title: str) -> Figure:
    """Position error norm of each follower vs time, both plants, and JSBSim minus ideal."""
    fig, axes = _new((9.6, 3.6), 1, 2 if jsb is not None else 1, squeeze=False)
    ax = axes[0, 0]
    _both_plants(ax, ideal, jsb, lambda r, i: (r["t_s"], r["err_m"][:, i]))
    ax.set_yscale("symlog", linthresh=1.0)
    _finish(ax, "t (s)", "|sigma_i position| (m)", title)
    if jsb is not None:
        ax = axes[0, 1]
        t, dev = deviation_m(jsb, ideal)
        for i in range(dev.shape[1]):
            ax.plot(t, dev[:, i], color=COLORS[i % len(COLORS)], label=f"UAV{i + 1}")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("|p JSBSim - p ideal| (m)")
        ax.set_title("difference, JSBSim minus ideal")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    return fig


def deviation_m(jsb: dict, ideal: dict) -> tuple[np.ndarray, np.ndarray]:
    """``|p_jsbsim - p_ideal|`` per follower at the JSBSim series' times the ideal run covers.

    The two series are decimated by their own run's length (a run that goes on to its cap keeps
    fewer samples per second), so their samples are paired by time, the ideal one interpolated.
    """
    t = jsb["t_s"][jsb["t_s"] <= ideal["t_s"][-1] + 1e-9]
    p = ideal["p_m"]
    at = np.stack(
        [[np.interp(t, ideal["t_s"], p[:, i, j]) for j in range(3)] for i in range(p.shape[1])]
    )  # (N, 3, K)
    return t, np.linalg.norm(jsb["p_m"][: len(t)] - at.transpose(2, 0, 1), axis=-1)


def acceleration_tracking(jsb: dict, title: str) -> Figure:
    """UAV1 commanded vs achieved acceleration per axis, saturated intervals shaded."""
    fig, axes = _new((9.6, 5.6), 3, 1, sharex=True)
    t = jsb["t_s"][: len(jsb["u_mps2"])]
    k = min(len(t), len(jsb["achieved_mps2"]))
    for j, (ax, name) in enumerate(zip(axes, ("x east", "y north", "z up"), strict=True)):
        ax.plot(t, jsb["u_mps2"][:, j], "k-", lw=1, label="commanded")
        ax.plot(t[:k], jsb["achieved_mps2"][:k, j], "tab:red", lw=1, label="achieved")
        spans = clipped_spans(t, jsb["clipped"][: len(t)], (t[-1] - t[0]) / _slices(ax))
        ax.broken_barh(
            spans,
            (0, 1),
            transform=ax.get_xaxis_transform(),
            color="0.85",
            label="a command clipped",
        )
        ax.set_ylabel(f"{name} (m/s^2)")
        ax.grid(alpha=0.3)
    axes[0].set_title(title)
    axes[0].legend(fontsize=7, ncol=3)
    axes[-1].set_xlabel("t (s)")
    return fig


def envelope(jsb: dict, title: str) -> Figure:
    """Inner-loop envelope of the followers: bank, alpha, load factor, throttle."""
    fig, axes = _new((9.6, 5.2), 2, 2, sharex=True)
    t = jsb["t_s"][: len(jsb["bank_rad"])]
    items = (
        ("bank_rad", "bank (deg)", np.degrees),
        ("alpha_rad", "alpha (deg)", np.degrees),
        ("load_factor", "load factor Nz (-)", None),
        ("throttle", "throttle (-)", None),
    )
    for ax, (key, label, conv) in zip(axes.flat, items, strict=True):
        data = jsb[key] if conv is None else conv(jsb[key])
        for i in range(data.shape[1]):
            ax.plot(t, data[:, i], color=COLORS[i % len(COLORS)], lw=1, label=f"UAV{i + 1}")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(title)
    axes[0, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    return fig


def coupling_sweep(series_by_gain: dict[float, dict], title: str, state: int = 0) -> Figure:
    """Fig. 12/13 analogue: max and absolute error of one state for each coupling gain."""
    fig, axes = _new((9.6, 3.6), 1, 2)
    for a, s in sorted(series_by_gain.items()):
        axes[0].plot(s["t_s"], s["max_error"][:, state], label=f"a = {a:g}")
        axes[1].plot(s["t_s"], s["abs_error"][:, state], label=f"a = {a:g}")
    axes[0].set_ylabel("max error, x (m)")
    axes[1].set_ylabel("absolute error, x (m)")
    for ax in axes:
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_title(title)
    return fig


def observer(ideal: dict, jsb: dict | None, title: str) -> Figure:
    """Fig. 11 analogue: observer error norm of each follower, log scale."""
    fig, ax = _new((6.4, 3.4))
    floor = 1e-6  # log scale: an exact zero would vanish
    _both_plants(
        ax, ideal, jsb, lambda r, i: (r["t_s"], np.maximum(r["obs_err"][:, i], floor)), "semilogy"
    )
    ax.axvline(3.0, color="k", lw=0.8, ls=":", label="3 s (paper)")
    ax.set_xlim(0, 10)
    _finish(ax, "t (s)", "|xhat_0i - x_0| (m, m/s)", title)
    return fig


def margins(values: dict[str, float | None], title: str) -> Figure:
    """Delay margins side by side: LMI, exact, observed per plant (bar chart)."""
    fig, ax = _new((6.4, 3.2))
    names = list(values)
    heights = [v if v is not None else 0.0 for v in values.values()]
    ax.bar(names, heights, color=["0.5", "k", *COLORS[: len(names) - 2]])
    ax.axhline(0.2, color="tab:red", ls="--", lw=1, label="paper's tau = 0.2 s")
    ax.set_ylabel("delay (s)")
    ax.set_title(title)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, axis="y")
    for label in ax.get_xticklabels():
        label.set_rotation(20)
        label.set_horizontalalignment("right")
    return fig


def states(ideal: dict, jsb: dict | None, title: str) -> Figure:
    """Figs 9-10 analogue: positions and velocities of every follower and the leader."""
    fig, axes = _new((9.6, 6.4), 2, 3, sharex=True)
    for j, axis in enumerate("xyz"):
        for row, (key, lead, unit) in enumerate((("p_m", "p0_m", "m"), ("v_mps", "v0_mps", "m/s"))):
            ax = axes[row, j]
            ax.plot(ideal["t_s"], ideal[lead][:, j], "k-", lw=1.2, label="leader")
            _both_plants(ax, ideal, jsb, lambda r, i, k=key, j=j: (r["t_s"], r[k][:, i, j]), lw=1)
            ax.set_ylabel(f"{'v' if row else 'p'}_{axis} ({unit})")
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    axes[0, 0].set_title(title)
    axes[0, 0].legend(fontsize=6, ncol=2)
    return fig


def trajectories_3d(ideal: dict, jsb: dict | None, title: str) -> Figure:
    """Fig. 8a analogue: 3-D trajectories, ideal solid, JSBSim dashed."""
    fig = Figure(figsize=(6.4, 5.0))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*ideal["p0_m"].T, "k-", lw=1.5, label="leader")
    _both_plants(ax, ideal, jsb, lambda r, i: r["p_m"][:, i].T, lw=1)
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_zlabel("z up (m)")
    ax.set_title(title)
    ax.legend(fontsize=6)
    return fig


def delay_profile(series: dict, title: str) -> Figure:
    """Fig. 18a analogue: the delay in effect over time."""
    fig, ax = _new((6.4, 2.6))
    ax.step(series["t_s"], series["tau_s"], where="post", color="k", lw=1)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("tau (s)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    return fig


def delay_comparison(by_label: dict[str, dict], title: str, follower: int = 0) -> Figure:
    """Figs 14-15 analogue: one follower's position error per axis for several variants."""
    fig, axes = _new((9.6, 3.2), 1, 3)
    for n, (label, s) in enumerate(by_label.items()):
        err = s["p_m"][:, follower] - s["p0_m"]
        for j, ax in enumerate(axes):
            ax.plot(s["t_s"], err[:, j], color=COLORS[n % len(COLORS)], lw=1, label=label)
    for j, ax in enumerate(axes):
        ax.set_xlabel("t (s)")
        ax.set_ylabel(f"p_{'xyz'[j]} - p0_{'xyz'[j]}, UAV{follower + 1} (m)")
        ax.grid(alpha=0.3)
    axes[0].set_title(title)
    axes[0].legend(fontsize=7)
    return fig


def ladder(rows: list[dict], labels: dict[str, str], title: str) -> Figure:
    """The fidelity ladder as stacked bars of summed IAE above the ideal model.

    One bar per scenario and airframe: the limits' and the lag's order-averaged (Shapley)
    contributions, then the cumulative increments of the rungs that contain them (point mass,
    6-DoF, disturbance); the bar is the whole gap. A row whose rung failed is drawn empty, with
    the rung named.
    """
    fig, ax = _new((9.6, 3.8))
    names = [f"{r['scenario']}\n{r['aircraft']}" for r in rows]
    rungs = [k for k in labels if k != "ideal"]
    bottom = np.zeros(len(rows))
    for j, rung in enumerate(rungs):

        def part(r: dict, rung: str = rung) -> float:
            if r.get("first_failed"):
                return 0.0
            if r.get("shapley") and rung in r["shapley"]:
                return r["shapley"][rung]
            return (r.get("increments") or {}).get(rung, 0.0)

        vals = np.array([part(r) for r in rows])
        label = labels[rung] + (" (Shapley)" if rung in ("limits", "lag") else "")
        ax.bar(names, vals, bottom=bottom, color=COLORS[j % len(COLORS)], label=label)
        bottom += vals
    for i, r in enumerate(rows):
        if r.get("first_failed"):
            f = r["first_failed"]
            ax.text(i, 0, f"fails at\n{labels[f['rung']]}", ha="center", va="bottom", fontsize=7)
    ax.set_ylabel("summed IAE above the ideal model (m s)")
    ax.set_title(title)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, axis="y")
    return fig


def validity_map(
    rows: list[dict], axis: str, plant: str, delays: dict[str, float], title: str
) -> Figure:
    """Held / not-held boundary over delay x an axis, from a bisection per delay.

    ``rows`` are margins rows of one plant and axis, each at a fixed delay (``at``); the
    region below the boundary is held. ``delays`` are the theory's margins to draw.
    """
    fig, ax = _new((6.4, 3.6))
    pts = sorted(
        (
            r["at"]["delay.tau_s"],
            r["critical"] if r["critical"] is not None else r["range"][1],
            r["critical"] is None,
        )
        for r in rows
    )
    tau = [p[0] for p in pts]
    edge = [p[1] for p in pts]
    ax.fill_between(tau, 0, edge, color="tab:green", alpha=0.25, step=None, label="held")
    ax.plot(tau, edge, "k.-", lw=1, label="boundary (bisection per delay)")
    for label, value in delays.items():
        if value:
            ax.axvline(
                value, ls="--", lw=1, color="tab:red" if "exact" in label else "0.4", label=label
            )
    ax.set_xlabel("delay tau (s)")
    ax.set_ylabel(
        {"gust": "tail gust amplitude (m/s)", "initial-error": "initial-error scale s (-)"}.get(
            axis, axis
        )
    )
    ax.set_title(f"{title}: {plant}")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return fig


def bandwidth(rows: list[dict], title: str) -> Figure:
    """The aircraft's stability boundary and the lag theory's against the inner-loop bandwidth."""
    fig, ax = _new((6.4, 3.4))
    rows = sorted(rows, key=lambda r: r["scale"])
    scale = [r["scale"] for r in rows]
    observed = [r["observed"]["critical"] or r["observed"]["held_up_to"] for r in rows]
    ax.plot(
        scale, observed, "o-", color="tab:blue", label="stability boundary (JSBSim, small errors)"
    )
    ax.plot(
        scale,
        [r["theory_s"] for r in rows],
        "s--",
        color="k",
        label="double integrator + measured lag (exact)",
    )
    for r in rows:
        ax.annotate(
            f"lag {r['lag_s']:.2f} s",
            (r["scale"], r["theory_s"]),
            fontsize=7,
            textcoords="offset points",
            xytext=(4, 4),
        )
    ax.set_xscale("log", base=2)
    ax.set_xlabel("inner-loop bandwidth (x the identification rules)")
    ax.set_ylabel("delay margin (s)")
    ax.set_title(title)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return fig


def error_bars(
    rows: list[dict], variants: dict[str, str], title: str, tolerance_m: float | None = None
) -> Figure:
    """Largest formation error over the criterion's window, per scenario and plant (log scale).

    ``rows`` are the report's "beyond the paper" or "leader manoeuvres" rows; ``variants``
    maps each observer variant (a key of ``row["observers"]``) to its legend label. A failed
    run is marked with a cross; ``tolerance_m`` is drawn as the held criterion's line.
    """
    fig, ax = _new((9.6, 4.4))
    names = [f"{r['scenario']}, {r['plant'].replace('pointmass:', 'point mass ')}" for r in rows]
    width = 0.8 / max(1, len(variants))
    x = np.arange(len(rows))
    for j, (key, label) in enumerate(variants.items()):
        vals, failed = [], []
        for i, r in enumerate(rows):
            cell = r["observers"].get(key)
            crit = (cell or {}).get("criterion") or {}
            value = crit.get("residual_max_m")
            if cell and cell.get("failure"):
                failed.append(i)
            vals.append(np.nan if value is None else max(value, 1e-6))
        pos = x + (j - (len(variants) - 1) / 2) * width
        ax.bar(pos, vals, width, color=COLORS[j % len(COLORS)], label=label)
        for i in failed:
            ax.plot(pos[i], 1.0, "kx")
    if tolerance_m is not None:
        ax.axhline(tolerance_m, color="k", ls="--", lw=0.8, label=f"tolerance {tolerance_m:g} m")
    ax.set_xticks(x, names, fontsize=7, rotation=60, ha="right")
    ax.set_yscale("log")
    ax.set_ylabel("largest error over the late window (m)")
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.grid(alpha=0.3, axis="y")
    return fig


def limit_cycle(delay_figures: dict[str, dict], tolerance_m: float, title: str) -> Figure:
    """Residual against the fixed delay, per plant: where a loop settles past its boundary.

    ``delay_figures`` is the summary's ``delay_margins.figures``: per plant the points of the
    precision search (``limit_cycle``) and the stability boundary (drawn dotted). A failed
    run is a cross at the top; the tolerance is the dashed line.
    """
    fig, ax = _new((7.2, 4.0))
    top = 1.0
    for j, (plant, f) in enumerate(delay_figures.items()):
        color = COLORS[j % len(COLORS)]
        pts = f.get("limit_cycle") or []
        ok = [p for p in pts if p["residual_max_m"] is not None and not p["failure"]]
        x = [p["value"] for p in ok]
        y = [max(p["residual_max_m"], 1e-6) for p in ok]
        top = max([top, *y])
        ax.plot(x, y, "o-", ms=3, color=color, label=plant)
        failed = [p["value"] for p in pts if p["failure"]]
        if failed:
            ax.plot(failed, [top] * len(failed), "x", color=color)
        boundary = (f.get("boundary") or {}).get("critical")
        if boundary is not None:
            ax.axvline(boundary, color=color, ls=":", lw=1)
    ax.axhline(tolerance_m, color="k", ls="--", lw=0.8, label=f"tolerance {tolerance_m:g} m")
    ax.set_yscale("log")
    ax.set_xlabel("fixed delay tau (s)")
    ax.set_ylabel("residual: largest error, last window (m)")
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    return fig


def tolerance_curves(
    rows: list[dict], tolerance_m: float, title: str, units: dict[str, str] | None = None
) -> Figure:
    """Each axis's margin read at 0.25-4x the tolerance, one panel per axis, a line per plant.

    The margin is the largest value held below the first crossing (``by_tolerance`` of a
    margins row); held over the whole range is an open marker at the top of the range, held
    nowhere a cross at its bottom; each panel's y axis spans the searched range. ``units``:
    each axis's unit, for the panels' y labels. The legend (plants and markers) takes the
    first empty panel, or goes below the grid.
    """
    axes = list(
        dict.fromkeys(
            r["axis"] + (f":{r['direction']}" if r["direction"] else "")
            for r in rows
            if r.get("by_tolerance")
        )
    )
    ncol = 3
    nrow = max(1, -(-len(axes) // ncol))
    spare = len(axes) < nrow * ncol
    fig, grid = _new((3.3 * ncol, 2.6 * nrow + (0 if spare else 0.5)), nrow, ncol, squeeze=False)
    plants = list(dict.fromkeys((r["aircraft"] or "ideal") for r in rows))
    for panel, label in zip(grid.flat, axes, strict=False):
        span = [np.inf, -np.inf]  # the searched range, the panel's y extent
        for r in rows:
            name = r["axis"] + (f":{r['direction']}" if r["direction"] else "")
            if name != label or not r.get("by_tolerance"):
                continue
            span = [min(span[0], r["range"][0]), max(span[1], r["range"][1])]
            color = COLORS[plants.index(r["aircraft"] or "ideal") % len(COLORS)]
            ks = sorted(r["by_tolerance"], key=float)
            x = [float(k) * tolerance_m for k in ks]
            reads = [r["by_tolerance"][k] for k in ks]
            y = [r["range"][0] if b["held_up_to"] is None else b["held_up_to"] for b in reads]
            panel.plot(x, y, "-", color=color, lw=1, label=r["aircraft"] or "ideal")
            for xi, yi, b in zip(x, y, reads, strict=True):
                marker = "o" if b["critical"] is None else ("x" if b["held_up_to"] is None else ".")
                panel.plot(xi, yi, marker, color=color, mfc="none" if marker == "o" else color)
        if span[1] > span[0]:  # a flat line reads against the whole range, not a zoomed noise
            pad = 0.05 * (span[1] - span[0])
            panel.set_ylim(span[0] - pad, span[1] + pad)
        panel.axvline(tolerance_m, color="k", ls="--", lw=0.6)
        panel.set_xscale("log", base=2)
        panel.set_title(label, fontsize=9)
        panel.set_xlabel("tolerance (m)", fontsize=8)
        unit = (units or {}).get(label.split(":")[0], "").strip("()")
        panel.set_ylabel(f"held up to ({unit})" if unit else "held up to", fontsize=8)
        panel.grid(alpha=0.3)
    for panel in list(grid.flat)[len(axes) :]:
        panel.set_visible(False)
    seen: dict[str, Any] = {}
    for panel in grid.flat:
        for h, lab in zip(*panel.get_legend_handles_labels(), strict=True):
            seen.setdefault(lab, h)
    grey = {"color": "0.4", "ls": "none"}
    seen["held up to"] = Line2D([], [], marker=".", **grey)
    seen["held over the range"] = Line2D([], [], marker="o", mfc="none", **grey)
    seen["held nowhere"] = Line2D([], [], marker="x", **grey)
    seen["mission tolerance"] = Line2D([], [], color="k", ls="--", lw=0.6)
    fig.suptitle(title)
    if spare:
        fig.tight_layout()
        legend = grid.flat[len(axes)]
        legend.set_visible(True)
        legend.axis("off")
        legend.legend(list(seen.values()), list(seen), loc="center", fontsize=8, frameon=False)
    else:
        fig.tight_layout(rect=(0, 0.5 / fig.get_figheight(), 1, 1))
        fig.legend(list(seen.values()), list(seen), loc="lower center", ncol=5, fontsize=8)
    return fig
