import json
import os
import shutil
from pathlib import Path

import pytest

from reports import build
from reports.build import short
from validation.cli import main
from validation.studies.validate import (
    ValidationSet,
    _verdict_convergence,
    _verdict_coupling,
    _verdict_delay_aware,
    _verdict_lmi,
    _verdict_observer,
    judge,
)

EVIL = "<script>alert(1)</script>"


def ok_run(final, status="ok", observer=0.5):
    return {
        "status": status,
        "final_error_m": final,
        "observer_convergence_s": observer,
        "iae": {"x": 1.0, "y": 1.0, "z": 1.0},
    }


def test_verdict_rules_on_synthetic_inputs():
    assert _verdict_convergence(ok_run(0.5), "ideal") == "holds"
    assert _verdict_convergence(ok_run(3.0), "ideal") == "holds with margin eroded"
    assert _verdict_convergence(ok_run(3.0), "jsbsim") == "holds"
    assert _verdict_convergence(ok_run(50.0), "jsbsim") == "fails"
    assert _verdict_convergence(ok_run(0.0, status="failed"), "jsbsim") == "fails"
    assert _verdict_convergence(None, "jsbsim") == "not testable"
    assert _verdict_observer(ok_run(0, observer=2.0)) == "holds"
    assert _verdict_observer(ok_run(0, observer=5.0)) == "holds with margin eroded"
    assert _verdict_observer(ok_run(0, observer=None)) == "fails"
    assert _verdict_coupling([100, 98, 96, 94]) == "holds"
    assert _verdict_coupling([100, 99.5, 99.4, 99.3]) == "holds with margin eroded"
    assert _verdict_coupling([100, 101, 102, 103]) == "fails"
    assert _verdict_delay_aware(ok_run(0.1), ok_run(10.0), "ideal") == "holds"
    assert _verdict_delay_aware(ok_run(0.1), ok_run(0.2), "ideal") == "fails"
    assert _verdict_lmi(1.7, True, {"observed_margin_s": 1.9}) == "holds"
    assert _verdict_lmi(1.7, True, {"observed_margin_s": 1.0}) == "holds with margin eroded"
    assert _verdict_lmi(1.7, True, {"observed_margin_s": 0.1}) == "fails"


def test_a_run_that_fails_in_jsbsim_gives_fails():
    vset = ValidationSet(("paper",), ("c172p",))
    failed = {**ok_run(0.2, status="failed"), "failure": {"reason": "stall"}}
    results = {
        ("ideal", "paper"): {"summary": ok_run(1e-5)},
        ("fly", "paper", "c172p"): {"summary": failed},
    }
    stability = {"lmi_max_tau_s": 1.7, "lmi_certifies_tau": True, "norm_bound_max_tau_s": 0.1}
    audit = {row["claim"]: row["verdicts"] for row in judge(results, vset, stability)}
    assert audit["convergence"] == {"ideal": "holds", "c172p": "fails"}
    assert audit["gust"] == {"ideal": "not testable", "c172p": "not testable"}
    assert audit["norm_bound"]["ideal"] == "fails"
    assert short({"observed_margin_s": 1.07}) == "observed 1.07 s"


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
    report, (_, summary, results, vset, pool) = report_run
    assert pool is not None  # validate drew the pages on its process pool
    build.build_report(tmp_path, summary, results, vset)
    pages = sorted(p.name for p in report.glob("*.html"))
    assert pages == sorted(p.name for p in tmp_path.glob("*.html"))
    for name in pages:
        assert (tmp_path / name).read_bytes() == (report / name).read_bytes(), name


def test_report_builds_with_audit_and_pages(report):
    summary = json.loads((report / "summary.json").read_text())
    claims = {row["claim"] for row in summary["audit"]}
    assert {"observer", "convergence", "coupling", "lmi", "norm_bound"} <= claims
    for row in summary["audit"]:
        assert set(row["verdicts"]) == {"ideal", "c172p"}
    assert summary["delay_margins"]["observed"]["c172p"] is not None
    html = (report / "index.html").read_text()
    assert "Claims audit" in html and "Table 4" in html and "Delay margin three ways" in html
    pages = sorted(p.name for p in report.glob("*.html"))
    assert len(pages) == 3  # index + two scenario pages
    assert any(report.glob("data/fly-observer-zero-c172p.npz"))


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
        shot = tmp_path / "index.png"
        browser.save_screenshot(str(shot))
        from PIL import Image

        pixels = Image.open(shot).convert("L").getextrema()
        assert pixels[1] - pixels[0] > 100  # not a blank page
    finally:
        browser.quit()
