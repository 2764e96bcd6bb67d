import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from wingman.reports import build
from wingman.validation.cli import main
from wingman.validation.studies import audit

EVIL = "<script>alert(1)</script>"


def summ(status="ok", verdict="converging", within=20.0, observer=0.5, final=0.1, residual=0.2):
    held = verdict in ("converging", "flat") and residual <= 1.1
    return {
        "status": status,
        "failure": {"reason": "stall", "time_s": 7.35, "aircraft": "UAV1"}
        if status == "failed"
        else None,
        "final_error_m": final,
        "observer_convergence_s": observer,
        "criterion": {
            "verdict": verdict,
            "held": held,
            "reason": verdict,
            "residual_max_m": residual,
            "tolerance_m": 1.1,
            "within_tolerance_from_s": within if held else None,
            "within_from_s": {"1": within if held else None},
        },
    }


def test_convergence_verdicts_name_their_cause():
    ideal = summ(within=22.0)
    join = {"time_s": 31.3, "binding": "climb", "follower": "UAV2", "distance_m": 150.0}
    assert audit.convergence(summ(within=24.0), ideal, join)["verdict"] == "holds"
    slow = audit.convergence(summ(within=58.0), ideal, join)
    assert slow["verdict"] == "slower" and "climb-limited: 150 m for UAV2" in slow["cause"]
    failed = audit.convergence(summ(status="failed"), ideal, join)
    assert failed["verdict"] == "fails" and "failed at 7.3 s (stall" in failed["cause"]
    limit_cycle = audit.convergence(summ(verdict="flat", residual=1.76), ideal, join)
    assert limit_cycle["verdict"] == "fails" and "flat, residual 1.76 m" in limit_cycle["cause"]
    assert limit_cycle["stability"] == "flat" and limit_cycle["residual_m"] == 1.76
    assert audit.convergence(summ(verdict="growing"), ideal, join)["verdict"] == "fails"
    assert audit.convergence(None, ideal, join)["verdict"] == "not testable"


def test_a_settling_at_80_s_is_converges_slower_not_fails():
    cell = audit.convergence(summ(within=80.0), summ(within=22.0), None)
    assert cell["verdict"] == "slower"


def test_the_minimum_join_time_of_a_climb():
    # 150 m below the slot at 4.8 m/s of sustained climb: at least 31 s
    limits = {
        "climb_rate_mps": 4.8,
        "descent_rate_mps": 9.0,
        "accel_mps2": 1.0,
        "decel_mps2": 1.0,
        "speed_up_mps": 15.0,
        "speed_down_mps": 12.0,
        "lateral_mps2": 6.9,
    }
    j = audit.min_join_time(np.array([[0.0, 0.0, -150.0]]), np.array([45.0, 0, 0]), limits)
    assert j["binding"] == "climb" and j["time_s"] == 150 / 4.8
    # 400 m behind: accelerate at 1 m/s^2 to +15 m/s (15 s, 112.5 m), cruise, decelerate
    j = audit.min_join_time(np.array([[-400.0, 0.0, 0.0]]), np.array([45.0, 0, 0]), limits)
    assert j["binding"] == "catch-up" and j["time_s"] == pytest.approx(400 / 15 + 15)
    # 100 m behind: the band's edge is never reached, 2 sqrt(d / a)
    j = audit.min_join_time(np.array([[-100.0, 0.0, 0.0]]), np.array([45.0, 0, 0]), limits)
    assert j["time_s"] == pytest.approx(20.0)


def test_coupling_against_its_control():
    def rows(xs):
        return {"near": [{"iae": x, "status": "ok"} for x in xs]}

    assert audit.coupling(rows([100, 101, 99]), rows([110, 111, 109]), "c")["verdict"] == "holds"
    assert audit.coupling(rows([110, 111, 109]), rows([100, 101, 99]), "c")["verdict"] == "fails"
    # a 0.1 % difference, tightly paired: practically equivalent within the 1 % margin
    same = audit.coupling(rows([1000.0, 1100.0, 900.0]), rows([1001.0, 1101.2, 900.8]), "c")
    assert same["verdict"] == "no effect" and "coupling better in 3 of 3" in same["cause"]
    # a spread wider than the margin: not resolved either way
    wide = audit.coupling(rows([1000.0, 1100.0, 900.0]), rows([1030.0, 1060.0, 915.0]), "c")
    assert wide["verdict"] == "unresolved"
    # the weaker of two distributions decides the cell
    both = {**rows([100, 101, 99]), "far": [{"iae": x, "status": "ok"} for x in (120, 121, 119)]}
    ctrl = {**rows([110, 111, 109]), "far": [{"iae": x, "status": "ok"} for x in (100, 101, 99)]}
    assert audit.coupling(both, ctrl, "c")["verdict"] == "fails"


def test_a_failed_rung_gives_a_ladder_row_without_shares():
    rungs = {
        "ideal": {"iae": 100.0, "status": "ok"},
        "limits": {"iae": 150.0, "status": "ok"},
        "jsbsim": {
            "iae": 90.0,
            "status": "failed",
            "failure": {"reason": "stall", "time_s": 7.35, "aircraft": "UAV1"},
        },
    }
    row = audit.ladder_row(rungs, ("ideal", "limits", "jsbsim"))
    assert row["shares"] is None and row["first_failed"]["rung"] == "jsbsim"


def test_ladder_shares_do_not_depend_on_the_order_of_limits_and_lag():
    # ideal 100; limits alone 150; lag alone 90; both 170; JSBSim 300
    rungs = {
        "ideal": {"iae": 100.0, "status": "ok"},
        "limits": {"iae": 150.0, "status": "ok"},
        "lag": {"iae": 170.0, "status": "ok"},
        "jsbsim": {"iae": 300.0, "status": "ok"},
    }
    names = ("ideal", "limits", "lag", "jsbsim")
    row = audit.ladder_row(rungs, names, {"iae": 90.0, "status": "ok"})
    # limits: (50 + 80) / 2 = 65; lag: (-10 + 20) / 2 = 5; interaction 170 - 150 - 90 + 100
    assert row["shapley"] == {"limits": 65.0, "lag": 5.0, "interaction": 30.0}
    assert row["shares"]["limits"] == pytest.approx(65 / 200)
    assert row["shapley"]["limits"] + row["shapley"]["lag"] == 70.0  # both together
    assert row["increments"]["jsbsim"] == 130.0  # cumulative, no share
    assert set(row["shares"]) == {"limits", "lag", "interaction"}


def test_a_failed_run_never_enters_an_iae_comparison():
    failed = {"status": "failed", "failure": {"reason": "stall", "time_s": 7.0, "aircraft": "UAV1"}}
    cell = audit.coupling(
        {"near": [{"iae": 1.0, "status": "ok"}]}, {"near": [{"iae": 9e9, **failed}]}, "c"
    )
    assert cell["verdict"] == "fails" and "failed at 7.0 s" in cell["cause"]


@pytest.fixture(scope="module")
def report_run(tmp_path_factory):
    """One small validation run (an escaped-name scenario and the observer) on the c172p.

    Returns the output folder and the arguments validate gave the report builder.
    """
    root = tmp_path_factory.mktemp("report")
    evil = root / "evil.toml"
    evil.write_text(f'base = "paper"\nname = "{EVIL}"\ndescription = "{EVIL} notes"\n')
    out = root / "out"
    calls, build_report = [], build.build_report

    def keep_inputs(*args):  # what validate hands the report, for the pool-vs-serial test
        calls.append(args)
        return build_report(*args)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(build, "build_report", keep_inputs)
        argv = ["validate", str(evil), "observer-zero", "--aircraft", "c172p", "--quick"]
        code = main([*argv, "--out", str(out), "--workers", "2"])
    assert code == 0
    return out, calls[0]


@pytest.fixture(scope="module")
def report(report_run):
    return report_run[0]


def test_pages_drawn_on_the_pool_equal_pages_drawn_in_one_process(report_run, tmp_path):
    report, (_, summary, results, vset, pool, formats) = report_run
    assert pool is not None  # validate drew the pages on its process pool
    build.build_report(tmp_path, summary, results, vset, None, formats)
    pages = sorted(p.name for p in report.glob("*.html"))
    assert pages == sorted(p.name for p in tmp_path.glob("*.html"))
    for name in pages:
        assert (tmp_path / name).read_bytes() == (report / name).read_bytes(), name


def test_report_builds_with_audit_and_pages(report):
    summary = json.loads((report / "summary.json").read_text())
    claims = {row["claim"] for row in summary["audit"]}
    assert {"convergence", "coupling", "delay_margin"} <= claims
    assert "observer" not in claims  # plant-independent: once, in the theory table
    for row in summary["audit"]:
        assert set(row["cells"]) == {"ideal", "c172p"}
    assert summary["margins"] == []  # a choice of scenarios runs them, not the set's studies
    theory = {t["claim"]: t for t in summary["theory"]}  # the plant-independent claims, once
    observer = next(t for c, t in theory.items() if c.startswith("Observer converges"))
    assert observer["verdict"] == "holds" and observer["value_s"] < 3.0
    assert set(summary["legend"]) >= {"holds", "slower", "eroded", "no effect", "not testable"}
    html = (report / "index.html").read_text()
    for section in (
        "How far the guarantees hold",
        "Claims audit",
        "Table 4",
        "Delay margins four ways",
        "Fidelity ladder",
        "Predicted against measured",
    ):
        assert section in html, section
    pages = sorted(p.name for p in report.glob("*.html"))
    assert len(pages) == 5  # index + both scenarios on both plants
    assert not any(report.glob("data/*.npz"))  # the series only with --series
    svgs = {p.stem for p in (report / "figures").glob("*.svg")}
    assert "delay-margins" in svgs and not any((report / "figures").glob("*.pdf"))
    for page in ("observer-zero-ideal.html", "observer-zero-c172p.html"):
        assert f'href="{page}"' in html  # the runs table links every page


def test_user_text_is_escaped(report):
    for page in report.glob("*.html"):
        assert EVIL not in page.read_text(), page.name
    assert any(
        "&lt;script&gt;alert(1)&lt;/script&gt;" in p.read_text() for p in report.glob("*.html")
    )


def _browser():
    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        chromium = None
    if not (chromium and driver):
        if os.environ.get("CI"):
            pytest.fail("CI must run the browser test: chromium/chromedriver/selenium missing")
        pytest.skip("chromium, chromedriver or selenium not installed: browser test skipped")
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for arg in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--window-size=1200,1600",
    ):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(driver), options=opts)


def test_report_renders_in_headless_chromium(report, tmp_path):
    browser = _browser()
    try:
        for page in sorted(report.glob("*.html")):
            browser.get(Path(page).as_uri())
            widths = browser.execute_script(
                "return Array.from(document.images).map(i => i.complete ? i.naturalWidth : 0)"
            )
            assert widths and all(w > 0 for w in widths), (page.name, widths)
            errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
            assert errors == [], errors
        browser.get((report / "index.html").as_uri())
        from selenium.webdriver.common.by import By

        # the table of contents leads to its sections, and a run's name to the run's page
        toc = browser.find_elements(By.CSS_SELECTOR, "nav.toc a")
        assert len(toc) >= 10
        for link in toc:
            target = link.get_attribute("href").split("#", 1)[1]
            assert browser.find_elements(By.ID, target), target
        toc[-1].click()
        assert browser.current_url.endswith("#runs")
        top, height = browser.execute_script(
            "return [document.getElementById('runs').getBoundingClientRect().top, innerHeight]"
        )
        assert 0 <= top < height  # scrolled to the section (the last one: as far as the page goes)
        runs = [
            a
            for a in browser.find_elements(By.CSS_SELECTOR, "#runs ~ * a, #runs a")
            if a.get_attribute("href").endswith(".html")
        ]
        assert runs, "no link to a run's page"
        name = runs[0].text
        runs[0].click()
        assert browser.current_url.endswith(".html") and "index.html" not in browser.current_url
        assert browser.find_elements(By.TAG_NAME, "h1"), name
        browser.get((report / "index.html").as_uri())
        shot = tmp_path / "index.png"
        browser.save_screenshot(str(shot))
        from PIL import Image

        pixels = Image.open(shot).convert("L").getextrema()
        assert pixels[1] - pixels[0] > 100  # not a blank page
    finally:
        browser.quit()


def test_summary_json_follows_its_shipped_schema(report):
    from importlib import resources

    import jsonschema

    schema = json.loads((resources.files("wingman.validation") / "summary.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    summary = json.loads((report / "summary.json").read_text())
    jsonschema.validate(summary, schema)
    broken = {**summary, "audit": [{"claim": "made up"}]}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(broken, schema)
    cell = schema["$defs"]["cell"]["properties"]
    assert set(cell["verdict"]["enum"]) == set(audit.LEGEND)  # every verdict word, "unresolved" too
    assert set(cell["class"]["enum"]) == set(audit.VERDICT_CLASS.values())


def test_error_bars_draw_each_variant_the_tolerance_and_failures():
    from wingman.reports import figures

    ok = {"criterion": {"window_max_error_m": 0.5}, "failure": None}
    failed = {"criterion": {"window_max_error_m": None}, "failure": {"reason": "stall"}}
    rows = [
        {"scenario": "turn", "plant": "ideal", "observers": {"a": ok, "b": ok}},
        {"scenario": "turn", "plant": "pointmass:c172p", "observers": {"a": failed}},
    ]
    fig = figures.error_bars(rows, {"a": "A", "b": "B"}, "t", 1.1)
    ax = fig.axes[0]
    assert len(ax.containers) == 2  # one bar group per variant
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["tolerance 1.1 m", "A", "B"]
    crosses = [line for line in ax.lines if line.get_marker() == "x"]
    assert len(crosses) == 1  # the failed run


def test_no_figure_prints_raw_mathtext(report):
    # log axes label their ticks as plain numbers; a "$" from a user's name stays literal
    svgs = list((report / "figures").glob("*.svg"))
    assert svgs
    for svg in svgs:
        text = svg.read_text()
        assert "mathdefault" not in text and "$10^" not in text, svg.name


def test_compacted_svg_paths_keep_every_vertex_to_a_hundredth_of_a_point():
    import io
    import re
    import xml.etree.ElementTree as ET

    import matplotlib
    from wingman.reports import figures
    from wingman.reports.figures import compact_paths

    fig = figures._new((4, 3))[0]
    t = np.linspace(0, 10, 300)
    fig.axes[0].plot(t, np.exp(-t / 3) * np.cos(5 * t) - 0.5)
    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        fig.savefig(buf, format="svg")
    raw = buf.getvalue()
    small = compact_paths(raw)
    data = [sum(len(d) for d in re.findall(rb' d="([^"]*)"', svg)) for svg in (raw, small)]
    assert data[1] < 0.7 * data[0], data  # the path data is most of a run figure's size

    def paths(svg: bytes) -> list[list[float]]:
        tree = ET.fromstring(svg)
        return [
            [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", p.get("d"))]
            for p in tree.iter("{http://www.w3.org/2000/svg}path")
        ]

    before, after = paths(raw), paths(small)
    assert [len(p) for p in before] == [len(p) for p in after]
    pairs = zip(before, after, strict=True)
    assert max(abs(a - b) for p, q in pairs for a, b in zip(p, q, strict=True)) <= 0.005 + 1e-9


def test_a_compacted_svg_holds_the_same_elements_texts_and_styles(tmp_path):
    import re
    import xml.etree.ElementTree as ET

    from wingman.reports import figures

    fig, ax = figures._new((4, 3))
    t = np.linspace(1, 10, 300)
    ax.semilogy(t, np.exp(t), label="UAV1 $x$")
    ax.set_ylabel("error (m)")  # a rotated text keeps its rotation
    ax.legend()
    figures._literal_text(fig)
    raw = figures._saved(fig, "svg", figures._tight_bbox_in(fig), {"svg.fonttype": "none"})
    small = figures.compact_svg(raw)
    assert len(small) < 0.9 * len(raw), (len(small), len(raw))  # 0.83 here

    def elements(svg: bytes) -> list[tuple]:
        out = []
        for e in ET.fromstring(svg).iter():
            attrs = {k: v for k, v in e.attrib.items() if k != "d"}
            if re.fullmatch(r"rotate\(-?0 \S+ \S+\)", attrs.get("transform", "")):
                del attrs["transform"]
            style = attrs.pop("style", "")
            out.append(
                (
                    e.tag,
                    (e.text or "").strip(),
                    sorted(attrs.items()),
                    re.sub(r"font-family:[^;]*", "", style),
                )
            )
        return out

    before, after = elements(raw), elements(small)
    assert len(before) == len(after)
    assert before == after
    assert b"rotate(-90" in small
    figures.embed(fig, "f", tmp_path)  # the pages' figures name two fallbacks, not ten
    page = (tmp_path / "f.svg").read_bytes()
    assert b"font-family: 'DejaVu Sans', 'Arial', 'Helvetica', sans-serif" in page
    # shown at one scale on every page: the px size is PAGE_PX_PER_PT x the drawing's, in pt
    root = ET.fromstring(page)
    box = [float(v) for v in root.get("viewBox").split()]
    shown = [float(root.get(k).removesuffix("px")) for k in ("width", "height")]
    assert shown == pytest.approx([figures.PAGE_PX_PER_PT * v for v in box[2:]], abs=0.5)


def test_thinned_lines_keep_every_slices_extremes_and_draw_the_same():
    import io

    import matplotlib
    import matplotlib.image as mpimg
    from wingman.reports import figures

    rng = np.random.default_rng(0)
    t = np.linspace(0, 180, 1801)
    noisy = np.cumsum(rng.normal(size=1801)) + 5 * rng.normal(size=1801)  # turbulence-like
    smooth = 10 * np.exp(-t / 40) * np.cos(t / 5)

    def drawn(thin: bool):
        fig, ax = figures._new((3.2, 2.4))
        ax.plot(t, noisy, lw=1)
        ax.plot(t, smooth, lw=1)
        ax.step(t, smooth, where="post")  # a step line keeps every vertex
        if thin:
            figures.thin_lines(fig)
        buf = io.BytesIO()
        with matplotlib.rc_context({"path.simplify": False}):
            fig.savefig(buf, format="png", dpi=144)
        buf.seek(0)
        return fig, mpimg.imread(buf)

    (full, exact), (thinned, thin) = drawn(False), drawn(True)
    slices = int(full.axes[0].get_position().width * 3.2 * 72 / figures.THIN_BIN_PT)
    for before, after in zip(full.axes[0].lines, thinned.axes[0].lines, strict=True):
        x, y = before.get_xdata(), before.get_ydata()
        xs, ys = after.get_xdata(), after.get_ydata()
        if before.get_drawstyle() != "default":
            assert len(xs) == len(x)
            continue
        assert len(xs) <= 2 * slices + 2 < len(x) / 4
        assert np.isin(xs, x).all() and (np.diff(xs) > 0).all()  # vertices of the line, in order
        assert (xs[0], xs[-1], ys.max(), ys.min()) == (x[0], x[-1], y.max(), y.min())
    changed = (np.abs(exact - thin).max(axis=2) > 0.25).mean()
    assert changed < 0.05, changed  # at twice the page's resolution


def test_clipped_spans_show_every_clipped_sample_and_merge_what_a_page_cannot_split():
    from wingman.reports.figures import clipped_spans

    t = np.arange(10) * 0.1
    clipped = np.array([0, 1, 0, 0, 0, 1, 1, 0, 1, 0], bool)
    np.testing.assert_allclose(
        clipped_spans(t, clipped, 0.05), [(0.1, 0.1), (0.5, 0.2), (0.8, 0.1)]
    )
    np.testing.assert_allclose(clipped_spans(t, clipped, 0.15), [(0.1, 0.1), (0.5, 0.4)])
    assert clipped_spans(t, np.zeros(10, bool), 0.1) == []


def test_the_pdf_keeps_every_vertex_the_svg_is_thinned(tmp_path):
    import re

    import matplotlib
    from wingman.reports import figures

    y = np.cumsum(np.random.default_rng(1).normal(size=3000))
    fig, ax = figures._new((3.2, 2.4))
    ax.plot(np.arange(3000.0), y, lw=1)
    with matplotlib.rc_context({"pdf.compression": 0, "path.simplify": False}):
        figures.embed(fig, "noisy", tmp_path, ("svg", "pdf"))
    pdf = (tmp_path / "noisy.pdf").read_bytes()
    assert len(re.findall(rb" l\n", pdf)) >= 2999  # a lineto per vertex
    svg = (tmp_path / "noisy.svg").read_text()
    vertices = max(len(re.findall(r"L", d)) for d in re.findall(r' d="([^"]*)"', svg))
    assert vertices < 3000 / 4


def test_the_deviation_pairs_the_two_series_by_time():
    """A 100-s JSBSim series keeps fewer samples per second than its 60-s ideal twin
    (``figure_series``' point budget): the difference panel pairs them by time, not by index.
    Two formations flying the same straight line deviate by nothing."""
    from wingman.reports.figures import deviation_m

    def series(t_end_s, step_s):
        t = np.arange(0.0, t_end_s + 1e-9, step_s)
        p = np.zeros((len(t), 2, 3))
        p[:, :, 0] = 45.0 * t[:, None] + np.array([0.0, 100.0])
        return {"t_s": t, "p_m": p}

    t, dev = deviation_m(series(100.0, 0.15), series(60.0, 0.1))
    assert t[-1] <= 60.0 and t[-1] > 59.8
    assert dev.shape == (len(t), 2) and np.abs(dev).max() < 1e-9


def test_tolerance_curves_name_their_units_and_markers_inside_the_figure():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from wingman.reports import figures

    def row(axis, aircraft, held_up_to, critical):
        reads = {k: {"held_up_to": held_up_to, "critical": critical} for k in ("0.5", "1", "2")}
        return {"axis": axis, "direction": None, "aircraft": aircraft, "range": [0, 2],
                "by_tolerance": reads}  # fmt: skip

    rows = [
        row("delay", None, 1.8, 1.81),
        row("delay", "c172p", None, 0.0),
        row("count", None, 2, None),
    ]
    fig = figures.tolerance_curves(rows, 1.1, "t", {"delay": "s", "count": "followers"})
    delay, count, legend = fig.axes[:3]
    assert delay.get_ylabel() == "held up to (s)" and count.get_ylabel() == "held up to (followers)"
    lo, hi = count.get_ylim()  # a flat line against the searched range [0, 2], not zoomed on it
    assert lo < 0 and hi > 2 and hi - lo < 2.5
    texts = [t.get_text() for t in legend.get_legend().get_texts()]
    assert texts == ["ideal", "c172p", "held up to", "held over the range", "held nowhere",
                     "mission tolerance"]  # fmt: skip
    renderer = FigureCanvasAgg(fig).get_renderer()
    inside = fig.bbox.padded(1)  # the legend in the spare panel, within the figure
    box = legend.get_legend().get_window_extent(renderer)
    assert inside.containsx(box.x0) and inside.containsx(box.x1) and inside.containsy(box.y0)
