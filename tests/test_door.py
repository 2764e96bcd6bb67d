"""The door: every input either runs or exits 2 with one line, fast; no traceback, no hang.

Generated inputs (hypothesis) for scenario, Monte Carlo spec, aircraft and bounds values, and a
regression test for each defect the door was built against.
"""

import json
import math
import re
import shlex
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from wingman.validation import cli
from wingman.validation.cli import main
from wingman.validation.loop.scenario import ScenarioError, load_aircraft
from wingman.validation.studies import check as chk
from wingman.validation.studies import montecarlo as mc
from wingman.validation.studies import workers

ROOT = Path(__file__).parents[1]
C172P = (ROOT / "aircraft" / "c172p.toml").read_text()
BOUNDS = (ROOT / "validation" / "bounds.toml").read_text()
FAST = ["--set", "simulation.horizon_s=2"]
REFUSE_S = 3.0  # a refusal must come this fast


def strict_json(text: str):
    def bad(token):
        raise ValueError(f"non-strict JSON token {token}")

    return json.loads(text, parse_constant=bad)


def run(capsys, *argv):
    start = time.perf_counter()
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err, time.perf_counter() - start


def one_line_refusal(code, out, err, took):
    assert code == 2, err
    assert out == "" and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and err.startswith("wingman: error:"), err
    assert took < REFUSE_S


# ---- generated inputs ---------------------------------------------------------------------

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.sampled_from([0, -1, 1e-9, 1e9, 1e300, -1e300, 0.2, 7, 1000.5]),
)


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return str(v)


VALUES = st.one_of(
    NUMBERS,
    st.booleans(),
    st.text(max_size=8),
    st.lists(NUMBERS, max_size=4),
    st.lists(st.lists(NUMBERS, min_size=3, max_size=3), min_size=4, max_size=4),
)
SCENARIO_KEYS = [
    "simulation.seed",
    "leader.position_m",
    "leader.velocity_mps",
    "formation.offsets_m",
    "formation.initial_position_m",
    "formation.initial_velocity_mps",
    "topology.pinning",
    "topology.adjacency",
    "observer.gain",
    "observer.init",
    "controller.feedback_gains",
    "controller.position_gain",
    "controller.velocity_gain",
    "controller.coupling_gain",
    "controller.coupling_form",
    "delay.kind",
    "delay.tau_s",
    "delay.min_s",
    "delay.max_s",
    "delay.period_s",
    "delay.link_extra_s",
    "gust.amplitude_mps",
    "gust.direction",
    "gust.start_s",
    "gust.duration_s",
    "turbulence.severity",
    "metrics.settling_fraction",
    "simulation.nonsense",
]


@settings(
    max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(key=st.sampled_from(SCENARIO_KEYS), value=VALUES)
def test_any_scenario_value_runs_or_is_refused_in_one_line(capsys, key, value):
    code, out, err, took = run(
        capsys, "ideal", "small-signal", *FAST, "--set", f"{key}={toml_value(value)}", "--json"
    )
    if code == 0:
        result = strict_json(out)
        assert result["status"] in ("ok", "failed")
        assert "Traceback" not in err
    else:
        one_line_refusal(code, out, err, took)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    key=st.sampled_from(["simulation.horizon_s", "simulation.rate_hz"]),
    value=st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(min_value=-(2**63), max_value=2**63 - 1),
    ),
)
def test_any_grid_either_runs_small_or_is_refused(capsys, key, value):
    # Grids that pass the caps can still be long to simulate, so the horizon is tried through
    # `stability --no-simulate` (which loads and checks the scenario without a run).
    setting = f"{key}={toml_value(value)}"
    if key == "simulation.rate_hz":
        argv = ["ideal", "small-signal", "--set", setting, "--set", "delay.kind=none", *FAST]
    else:
        argv = ["stability", "small-signal", "--no-simulate", "--set", setting]
    code, out, err, took = run(capsys, *argv, "--json")
    if code == 0:
        strict_json(out)
    else:
        one_line_refusal(code, out, err, took)


def spec_text(n, seed, plants, low, high, dist, extra) -> str:
    return (
        f'base = "small-signal"\nplants = {toml_value(plants)}\nn = {toml_value(n)}\n'
        f"seed = {toml_value(seed)}\n"
        f'[[vary]]\nkey = "delay.tau_s"\ndist = {json.dumps(dist)}\n'
        f"low = {toml_value(low)}\nhigh = {toml_value(high)}\n{extra}"
    )


@settings(max_examples=150, deadline=None)
@given(
    n=st.one_of(NUMBERS, st.booleans(), st.text(max_size=3)),
    seed=st.one_of(NUMBERS, st.booleans()),
    plants=st.one_of(
        st.lists(st.sampled_from(["ideal", "c172p", "moon", ""]), max_size=3), st.text(max_size=4)
    ),
    low=NUMBERS,
    high=NUMBERS,
    dist=st.sampled_from(["uniform", "choice", "normal", "horizontal_direction"]),
    extra=st.sampled_from(["", "sigma = 1.0\n", '[set]\n"delay.nope" = 1\n', "vary = 3\n"]),
)
def test_any_monte_carlo_spec_loads_or_is_refused(
    tmp_path_factory, n, seed, plants, low, high, dist, extra
):
    path = tmp_path_factory.mktemp("spec") / "s.toml"
    path.write_text(spec_text(n, seed, plants, low, high, dist, extra))
    start = time.perf_counter()
    try:
        spec = mc.load_spec(str(path))
    except ScenarioError as exc:
        assert "\n" not in str(exc)
    else:
        assert isinstance(spec.n, int) and not isinstance(spec.n, bool) and spec.n >= 1
        assert spec.plants and all(p in ("ideal", "c172p") for p in spec.plants)
        assert all(math.isfinite(v.low) and v.low < v.high for v in spec.vary)
    assert time.perf_counter() - start < REFUSE_S


AIRCRAFT_KEYS = re.findall(r"^(\w+) = [-0-9.]+", C172P, flags=re.M)


@settings(max_examples=150, deadline=None)
@given(key=st.sampled_from(AIRCRAFT_KEYS), value=VALUES)
def test_any_aircraft_value_loads_or_is_refused(tmp_path_factory, key, value):
    line = f"{key} = {toml_value(value)}"
    text = re.sub(rf"^{key} = .*$", lambda _: line, C172P, count=1, flags=re.M)
    path = tmp_path_factory.mktemp("ac") / "ac.toml"
    path.write_text(text)
    try:
        a = load_aircraft(str(path))
    except ScenarioError as exc:
        assert "\n" not in str(exc) and "ac.toml" in str(exc)
    else:
        lim = a.limits
        assert lim.speed_min_mps < a.trim.speed_mps < lim.speed_max_mps  # true, at trim altitude
        assert lim.speed_min_cas_mps < lim.speed_max_cas_mps < lim.vne_cas_mps
        assert a.authority.along_track_min_mps2 < 0 < a.authority.along_track_max_mps2


@settings(max_examples=120, deadline=None)
@given(
    key=st.sampled_from(["scenario", "plant", "aircraft", "metric", "max", "min", "why", "x"]),
    value=VALUES,
)
def test_any_bound_value_loads_or_is_refused(tmp_path_factory, key, value):
    row = {
        "scenario": '"paper"',
        "plant": '"ideal"',
        "metric": '"final_error_m"',
        "max": "1.0",
        "why": '"test"',
    }
    row[key] = toml_value(value)
    text = "[[bound]]\n" + "".join(f"{k} = {v}\n" for k, v in row.items())
    path = tmp_path_factory.mktemp("b") / "bounds.toml"
    path.write_text(text)
    try:
        bounds, _ = chk.load_bounds(path)
    except ScenarioError as exc:
        assert "\n" not in str(exc)
    else:
        b = bounds[0]
        assert b.metric in chk.PLANT_METRICS[b.plant]
        assert all(v is None or math.isfinite(v) for v in (b.max, b.min))


# ---- regression tests, one per defect -----------------------------------------------------


def test_internal_error_is_exit_3_in_one_line_and_debug_shows_the_traceback(capsys, monkeypatch):
    def boom(scenario):
        raise RuntimeError("stand-in defect")

    monkeypatch.setattr(cli, "ideal_result", boom)
    code, _, err, _ = run(capsys, "ideal", "paper")
    assert code == 3 and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "internal error: RuntimeError: stand-in defect" in err
    code, _, err, _ = run(capsys, "--debug", "ideal", "paper")
    assert code == 3 and "Traceback" in err


def test_a_diverging_run_is_strict_json_with_null_and_reason_nan(capsys):
    code, out, err, _ = run(
        capsys, "ideal", "paper", "--set", "controller.feedback_gains=[1e4,1e4,1e4,1e4]", "--json"
    )
    res = strict_json(out)
    assert code == 0 and res["status"] == "failed" and res["failure"]["reason"] == "nan"
    assert res["final_error_m"] is None
    assert not re.search(r"\w+Warning: ", err)  # no raw numpy warning on the terminal


@pytest.mark.parametrize(
    "text, needle",
    [
        ('base = "self.toml"\n', "base includes itself"),
        ('base = "other.toml"\n', "base includes itself"),
        ('base = "paper"\n[simulation]\nhorizon_s = 0.01\n', "shorter than one control period"),
        ('base = "paper"\n[simulation]\nhorizon_s = 80000.0\n', "cap of 1000000"),
        ('base = "paper"\n[delay]\ntau_s = 599.0\n[simulation]\nrate_hz = 1000\n', "cap of 100000"),
        ('base = "paper"\n[gust]\namplitude_mps = 1e9\n', "gust.amplitude_mps must be in"),
    ],
)
def test_bad_scenario_files_are_refused(tmp_path, capsys, text, needle):
    (tmp_path / "self.toml").write_text(text)
    (tmp_path / "other.toml").write_text('base = "self.toml"\n')
    code, out, err, took = run(capsys, "ideal", str(tmp_path / "self.toml"))
    one_line_refusal(code, out, err, took)
    assert needle in err


def test_undecodable_scenario_file_is_refused(tmp_path, capsys):
    path = tmp_path / "bytes.toml"
    path.write_bytes(b"\xff\xfe\x00[simulation]")
    code, out, err, took = run(capsys, "ideal", str(path))
    one_line_refusal(code, out, err, took)
    assert "not UTF-8" in err and "bytes.toml" in err


def test_a_sweep_is_capped_and_checked_before_it_runs(capsys):
    one_line_refusal(
        *run(capsys, "ideal", "paper", "--sweep", "controller.coupling_gain=0:1e9:1e-9")
    )
    code, out, err, took = run(capsys, "ideal", "paper", "--sweep", "delay.tau_s=0.2,0.21")
    one_line_refusal(code, out, err, took)
    assert "[1/" not in err  # the bad point was found before the first run


@pytest.mark.parametrize(
    "key, value, needle",
    [
        ("speed_min_cas_mps", "50.0", "speeds must be ordered"),
        ("along_track_max_mps2", "-1.0", "along_track_max_mps2"),
        ("load_factor_max", "0.9", "load factors must be ordered"),
        ("fail_bank_deg", "20.0", "bank limits"),
        ("altitude_m", "-5.0", "trim.altitude_m"),
    ],
)
def test_inconsistent_aircraft_files_are_refused(tmp_path, capsys, key, value, needle):
    path = tmp_path / "ac.toml"
    path.write_text(re.sub(rf"^{key} = .*$", f"{key} = {value}", C172P, count=1, flags=re.M))
    code, out, err, took = run(capsys, "fly", "small-signal", "--aircraft", str(path))
    one_line_refusal(code, out, err, took)
    assert needle in err and "ac.toml" in err


def test_an_aircraft_model_missing_from_the_wheel_is_refused(tmp_path, capsys):
    path = tmp_path / "ac.toml"
    path.write_text(C172P.replace('model = "c172p"', 'model = "c999"'))
    code, out, err, took = run(capsys, "fly", "small-signal", "--aircraft", str(path))
    one_line_refusal(code, out, err, took)
    assert "no aircraft model 'c999'" in err


def test_a_control_rate_that_does_not_divide_the_jsbsim_rate_is_refused(capsys):
    code, out, err, took = run(
        capsys, "fly", "small-signal", "--set", "simulation.rate_hz=7", "--set", "delay.kind=none"
    )
    one_line_refusal(code, out, err, took)
    assert "does not divide the JSBSim rate" in err


def test_check_that_checks_nothing_is_refused(tmp_path, capsys):
    code, out, err, took = run(capsys, "check", "--scenarios", "papr", "--out", str(tmp_path / "o"))
    one_line_refusal(code, out, err, took)
    assert "selects no case" in err
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    code, out, err, took = run(
        capsys, "check", "--bounds", str(empty), "--out", str(tmp_path / "o")
    )
    one_line_refusal(code, out, err, took)
    assert "no [[bound]]" in err


def test_a_baseline_with_a_missing_or_extra_channel_fails():
    ref = {"t_s": [0.0, 0.5], "a": [1.0, 1.0], "b": [2.0, 2.0]}
    missing = {"t_s": [0.0, 0.5], "a": [1.0, 1.0]}
    extra = {**ref, "c": [0.0, 0.0]}
    assert any(r["channel"] == "b" for r in chk.compare(ref, missing, 1e-6))
    assert any("not in the baseline" in r["channel"] for r in chk.compare(ref, extra, 1e-6))
    assert chk.compare(ref, dict(ref), 1e-6) == []


def test_a_corrupt_baseline_is_exit_2_naming_the_file(tmp_path):
    path = tmp_path / "b.json"
    path.write_text('{"t_s": [0, 1], "a": [1]}')
    with pytest.raises(ScenarioError, match=r"b\.json: corrupt baseline"):
        chk.read_baseline(path)
    path.write_text("{not json")
    with pytest.raises(ScenarioError, match=r"b\.json: corrupt baseline"):
        chk.read_baseline(path)


def test_out_that_is_a_file_or_unwritable_is_refused_at_once(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    for argv in (
        ["validate", "--quick", "--out", str(afile)],
        ["montecarlo", "smoke", "--out", str(afile)],
        ["fly", "small-signal", "--save", str(afile)],
        ["check", "--out", str(afile / "sub")],
    ):
        code, out, err, took = run(capsys, *argv)
        one_line_refusal(code, out, err, took)
    code, out, err, took = run(capsys, "validate", "--out", "/proc/wingman-report")
    one_line_refusal(code, out, err, took)


def test_a_spec_name_never_leaves_the_output_folder(tmp_path, monkeypatch, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(
        'name = "../../escaped"\nbase = "small-signal"\nplants = ["ideal"]\nn = 1\n'
        '[set]\n"simulation.horizon_s" = 1.0\n'
    )
    monkeypatch.chdir(tmp_path)
    assert main(["montecarlo", str(spec), "--workers", "1"]) == 0
    capsys.readouterr()
    (folder,) = (tmp_path / "out" / "montecarlo").iterdir()
    assert (folder / "summary.html").exists() and "/" not in folder.name
    assert not (tmp_path.parent / "escaped").exists() and not (tmp_path / "escaped").exists()


def test_identify_write_writes_the_path_it_was_given(tmp_path, monkeypatch, capsys):
    import wingman.aircraft.identify as ident

    path = tmp_path / "mine.toml"
    path.write_text(C172P)
    written = []
    monkeypatch.setattr(
        ident,
        "identify",
        lambda config: (config, {"sensitivities": {}, "rise_time_s": {}, "authority": {}}),
    )
    monkeypatch.setattr(ident, "write_all_tables", lambda target, c: written.append(target))
    assert main(["identify", str(path), "--write"]) == 0
    assert written == [path]


def test_an_unparsable_or_unreachable_scheduler_is_exit_2_fast(tmp_path, capsys, monkeypatch):
    code, out, err, took = run(
        capsys, "montecarlo", "smoke", "--scheduler", "nonsense", "--out", str(tmp_path / "a")
    )
    one_line_refusal(code, out, err, took)
    monkeypatch.setattr(workers, "SCHEDULER_TIMEOUT_S", 1)
    start = time.perf_counter()
    code, _, err, _ = run(
        capsys,
        "montecarlo",
        "smoke",
        "--scheduler",
        "tcp://127.0.0.1:9",
        "--out",
        str(tmp_path / "b"),
    )
    assert code == 2 and "no scheduler answered within 1 s" in err
    assert time.perf_counter() - start < 10


RESUME_SPEC = """name = "r"
base = "small-signal"
plants = ["ideal"]
n = 2
seed = 5
[set]
"simulation.horizon_s" = 2.0
[[vary]]
key = "delay.tau_s"
dist = "uniform"
low = 0.0
high = 0.5
"""


def test_resume_refuses_another_spec_or_a_smaller_n_and_extends_a_larger_one(tmp_path, capsys):
    spec, out = tmp_path / "s.toml", str(tmp_path / "o")
    spec.write_text(RESUME_SPEC)
    assert main(["montecarlo", str(spec), "--workers", "1", "--out", out]) == 0
    manifest = json.loads((Path(out) / "manifest.json").read_text())
    assert manifest["spec_text"] == RESUME_SPEC and manifest["n"] == 2
    spec.write_text(RESUME_SPEC.replace("high = 0.5", "high = 0.6"))
    capsys.readouterr()
    assert main(["montecarlo", str(spec), "--workers", "1", "--out", out, "--resume"]) == 2
    assert "the spec text" in capsys.readouterr().err
    spec.write_text(RESUME_SPEC)
    assert main(["montecarlo", str(spec), "--n", "1", "--out", out, "--resume"]) == 2
    assert "smaller than the stored batch's n = 2" in capsys.readouterr().err
    assert (
        main(["montecarlo", str(spec), "--n", "3", "--workers", "1", "--out", out, "--resume"]) == 0
    )
    assert "extending the batch from 2 to 3 samples" in capsys.readouterr().err
    assert sorted(mc.read_results(Path(out))["sample"]) == [0, 1, 2]


def test_a_corrupt_part_is_named_and_recomputed_on_resume(tmp_path, capsys):
    spec, out = tmp_path / "s.toml", tmp_path / "o"
    spec.write_text(RESUME_SPEC)
    assert main(["montecarlo", str(spec), "--workers", "1", "--out", str(out)]) == 0
    before = mc.read_results(out)
    part = sorted(out.glob("part-*.parquet"))[0]
    part.write_bytes(b"garbage")
    capsys.readouterr()
    assert main(["montecarlo", str(spec), "--workers", "1", "--out", str(out), "--resume"]) == 0
    assert part.name in capsys.readouterr().err
    after = mc.read_results(out)
    cols = ["sample", "plant", "final_error_m", "iae_x"]
    pd.testing.assert_frame_equal(before[cols], after[cols])


def test_summary_survives_zero_and_full_cells_an_all_failed_batch_and_one_sample(tmp_path):
    from wingman.reports.montecarlo import build_summary

    spec = mc.load_spec("smoke", n=11)
    base = {
        "plant": "ideal",
        "aircraft": "",
        "status": "ok",
        "iae_x": 1.0,
        "iae_y": 1.0,
        "iae_z": 1.0,
        "failure_reason": "",
    }
    footer = {"wingman_version": "t", "jsbsim_version": "t", "command": "t"}
    cases = {
        "none_held": [
            {**base, "sample": k, "held": False, "final_error_m": 9.0, "in.delay.tau_s": 0.1 * k}
            for k in range(11)
        ],
        "all_held": [
            {**base, "sample": k, "held": True, "final_error_m": 0.1, "in.delay.tau_s": 0.1 * k}
            for k in range(11)
        ],
        "all_failed": [
            {
                "sample": k,
                "plant": "ideal",
                "aircraft": "",
                "status": "error",
                "failure_reason": "x",
                "held": False,
            }
            for k in range(3)
        ],
        "one_sample": [
            {**base, "sample": 0, "held": True, "final_error_m": 0.1, "in.delay.tau_s": 0.2}
        ],
    }
    for name, rows in cases.items():
        folder = tmp_path / name
        folder.mkdir()
        path = build_summary(
            folder,
            spec,
            pd.DataFrame(rows),
            mc.wilson_interval,
            lambda k: mc.sample_overrides(spec, k),
            footer,
        )
        assert "<html" in path.read_text().lower()
    for k, n in ((0, 11), (11, 11), (0, 1), (1, 1)):
        lo, hi = mc.wilson_interval(k, n)
        assert 0.0 <= lo <= k / n <= hi <= 1.0


def test_dollar_signs_in_names_do_not_break_figures():
    from wingman.reports import figures

    fig, ax = figures._new((3, 2))
    ax.plot([0, 1], [0, 1], label="UAV $1")
    figures._finish(ax, "t (s)", "e (m)", "scenario $x$ y_{")
    assert figures.to_data_uri(fig).startswith("data:image/png;base64,")


def test_exit_codes_are_documented_in_the_readme():
    readme = (ROOT / "README.md").read_text()
    for code, meaning in cli.EXIT_CODES.items():
        assert re.search(rf"\|\s*{code}\s*\|\s*{re.escape(meaning)}", readme), (code, meaning)


def test_nan_metrics_in_summaries_are_null(tmp_path):
    from wingman.validation.output import dumps

    text = dumps({"a": float("nan"), "b": [np.inf, 1.0], "c": np.float64("-inf")})
    assert strict_json(text) == {"a": None, "b": [None, 1.0], "c": None}


def test_stability_caps_what_it_cannot_compute_and_says_so(capsys):
    # a 600 s delay is 36000 steps (every mode's polynomial that degree), a 600 s broadcast
    # period a 288096-state monodromy: both were a hang or a MemoryError (exit 3)
    code, out, _, _ = run(
        capsys, "stability", "paper", "--no-simulate", "--json", "--set", "delay.tau_s=600.0"
    )
    res = strict_json(out)
    assert code == 0 and res["discrete_spectral_radius_at_tau"] is None
    assert any(
        "more than the 600 the sampled loop's exact check examines" in n for n in res["notes"]
    )
    assert res["discrete_delay_margin_steps"] == 110  # what is below the cap is still computed
    code, out, _, _ = run(
        capsys, "stability", "paper", "--no-simulate", "--json",
        "--set", "network.broadcast_period_s=600.0",
    )  # fmt: skip
    res = strict_json(out)
    assert code == 0 and res["network"]["computed"] is False
    assert "more than the cap of 4000" in res["network"]["why"]


def test_stability_at_the_follower_cap_finishes_in_under_a_minute(capsys):
    """It ran 5 min 39 s: 256 equal Schur blocks of a chain, each its own LMI variables."""
    start = time.perf_counter()
    code, out, _, _ = run(
        capsys, "stability", "scale", "--no-simulate", "--json", "--set", "formation.count=256"
    )
    took = time.perf_counter() - start
    capped = strict_json(out)
    code16, out16, _, _ = run(capsys, "stability", "scale", "--no-simulate", "--json")
    small = strict_json(out16)
    assert code == code16 == 0 and took < 60
    for key in ("lmi_max_tau_s", "lmi_wirtinger_max_tau_s", "lmi_interval_max_tau_s"):
        assert capped[key] == pytest.approx(small[key], abs=2e-3), key  # a chain: N-free
    assert capped["exact_delay_margin_s"] == pytest.approx(small["exact_delay_margin_s"])


@pytest.mark.slow
def test_stability_of_a_ring_at_the_cap_says_what_it_does_not_compute(capsys):
    start = time.perf_counter()
    code, out, _, _ = run(
        capsys, "stability", "scale", "--no-simulate", "--json",
        "--set", "formation.count=256", "--set", "topology.graph=ring",
    )  # fmt: skip
    res = strict_json(out)
    assert code == 0 and time.perf_counter() - start < 60
    assert res["lmi_max_tau_s"] is None and res["discrete_delay_margin_steps"] is None
    notes = " ".join(res["notes"])
    assert "more than the cap of 16: not computed" in notes
    assert "more than the cap of 4000 root searches: not computed" in notes


@pytest.mark.parametrize(
    "axis, needle",
    [
        ("delay=0:1e9", "delay range lies in [0, 600] s"),
        ("turn=0:90", "turn range lies in [0, 30] deg/s"),
        ("loss=0:2", "loss range lies in [0, 1]"),
    ],
)
def test_a_margin_range_outside_the_physical_one_is_refused_at_parse(capsys, axis, needle):
    code, out, err, took = run(capsys, "margins", "paper", "--plant", "ideal", "--axis", axis)
    one_line_refusal(code, out, err, took)
    assert needle in err


def test_an_aircraft_file_that_no_case_flies_is_refused(tmp_path, capsys):
    bounds = tmp_path / "bounds.toml"
    bounds.write_text(
        "[baseline]\nrate_hz = 2\ntolerance_m = { ideal = 1e-6, jsbsim = 0.5 }\n"
        '[[bound]]\nscenario = "paper"\nplant = "ideal"\nmetric = "final_error_m"\n'
        'max = 1e-3\nwhy = "test"\n'
    )
    code, out, err, took = run(
        capsys, "check", "--bounds", str(bounds), "--aircraft-file",
        str(ROOT / "aircraft" / "c172p.toml"), "--out", str(tmp_path / "o"),
    )  # fmt: skip
    one_line_refusal(code, out, err, took)
    assert "no case of" in err and "flies c172p" in err


def test_an_unknown_airframe_in_a_fleet_is_refused_on_the_ideal_model_too(capsys):
    fleet = '["c172p","nonexistent","c172p","c172p","c172p"]'
    code, out, err, took = run(capsys, "ideal", "paper", "--set", f"formation.aircraft={fleet}")
    one_line_refusal(code, out, err, took)
    assert "formation.aircraft[1]: unknown aircraft 'nonexistent'" in err


def test_a_switching_time_off_the_control_grid_is_refused(capsys):
    schedule = (
        "[{start_s = 10.00001, pinning = [1, 0, 0, 0], adjacency = "
        "[[0,0,0,0,0],[1,0,0,0,0],[0,1,0,0,0],[0,0,1,0,0],[0,0,0,1,0]]}]"
    )
    code, out, err, took = run(capsys, "ideal", "paper", "--set", f"topology.schedule={schedule}")
    one_line_refusal(code, out, err, took)
    assert "start_s = 10.00001 s is not on the control grid" in err


# ---- the second corpus: what slipped past the door -------------------------------------------

SET_KEYS = {  # leaf keys and values that load, to combine as dotted keys or section tables
    ("simulation", "horizon_s"): st.sampled_from([1.0, 2.0, 3.0]),
    ("simulation", "seed"): st.integers(0, 9),
    ("delay", "tau_s"): st.sampled_from([0.0, 0.1, 0.2]),
    ("delay", "kind"): st.sampled_from(["fixed", "none"]),
    ("controller", "coupling_gain"): st.sampled_from([0.0, 0.3, 0.5]),
    ("criterion", "tolerance_m"): st.sampled_from([0.5, 1.1]),
}
SET_ITEMS = st.lists(
    st.tuples(st.sampled_from(sorted(SET_KEYS)), st.booleans()), min_size=1, max_size=7
).flatmap(lambda picks: st.tuples(st.just(picks), st.tuples(*(SET_KEYS[key] for key, _ in picks))))


@settings(max_examples=80, deadline=None)
@given(items=SET_ITEMS)
def test_any_set_combination_merges_by_the_rule_or_is_refused_naming_the_key(items):
    """Section tables stand for their keys; every leaf lands; a leaf given twice is exit 2."""
    from wingman.validation.loop.scenario import load_scenario, merge_overrides, parse_override

    picks, values = items
    texts, leaves = [], []
    groups: dict[str, list[tuple[str, object]]] = {}
    for ((section, key), as_table), value in zip(picks, values, strict=True):
        leaves.append((f"{section}.{key}", value))
        if as_table:
            groups.setdefault(section, []).append((key, value))
        else:
            texts.append(f"{section}.{key}={toml_value(value)}")
    for section, pairs in groups.items():
        if len({k for k, _ in pairs}) < len(pairs):  # a table cannot hold a key twice
            return
        inner = ", ".join(f"{k} = {toml_value(v)}" for k, v in pairs)
        texts.append(f"{section}={{{inner}}}")
    repeated = len({k for k, _ in leaves}) < len(leaves)
    try:
        merged = merge_overrides([parse_override(t) for t in texts])
    except ScenarioError as exc:
        assert repeated and "is already set" in str(exc)
        assert len(str(exc).splitlines()) == 1
        return
    assert not repeated
    s = load_scenario("small-signal", merged)
    for dotted, value in leaves:
        section, key = dotted.split(".")
        assert getattr(getattr(s, section), key) == value, dotted
    base = load_scenario("small-signal")
    untouched = {f.name for f in dataclasses_fields(s.simulation)} - {
        k.split(".")[1] for k, _ in leaves if k.startswith("simulation.")
    }
    for key in untouched:  # a section table keeps the file's other keys
        assert getattr(s.simulation, key) == getattr(base.simulation, key), key


def dataclasses_fields(obj):
    import dataclasses

    return dataclasses.fields(obj)


@settings(max_examples=150, deadline=None)
@given(
    start=st.floats(allow_nan=True, allow_infinity=True),
    stop=st.floats(allow_nan=True, allow_infinity=True),
    step=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e-320])),
)
def test_any_sweep_range_is_capped_or_refused_never_an_internal_error(start, stop, step):
    text = f"controller.coupling_gain={start!r}:{stop!r}:{step!r}"
    try:
        key, values = cli.parse_sweep(text)
    except ScenarioError as exc:
        assert len(str(exc).splitlines()) == 1
        return
    assert key == "controller.coupling_gain" and 1 <= len(values) <= cli.MAX_SWEEP_POINTS
    assert all(math.isfinite(v) for v in values)


@pytest.mark.parametrize(
    "argv, needle",
    [
        (
            ["--sweep", "simulation.seed=1,2", "--sweep", "delay.tau_s=0,0.1"],
            "--sweep given 2 times",
        ),
        (["--set", "simulation.seed=3", "--sweep", "simulation.seed=1,2"], "also given by --set"),
        (["--set", "simulation.seed=3", "--set", "simulation={seed = 4}"], "is already set"),
        (["--set", "criterion.window_s=1e-9"], "criterion.window_s must be in [2"),
        (
            ["--set", "observer.design=lqr", "--set", "observer.lqr_r=1e-300"],
            "Riccati equation of Appendix B cannot be solved",
        ),
        (["--sweep", "simulation.horizon_s=1:2:1e-320"], "more than the cap of 1000"),
    ],
)
def test_the_second_corpus_of_bad_inputs_is_refused_in_one_line(capsys, argv, needle):
    code, out, err, took = run(capsys, "ideal", "small-signal", *FAST, *argv)
    one_line_refusal(code, out, err, took)
    assert needle in err, err


def test_an_empty_or_garbage_answering_scheduler_is_exit_2(tmp_path, capsys):
    import socket
    import threading

    code, out, err, took = run(
        capsys, "montecarlo", "smoke", "--scheduler", "", "--out", str(tmp_path / "a")
    )
    one_line_refusal(code, out, err, took)
    assert "--scheduler" in err and not (tmp_path / "a").exists()
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]

    def answer():
        for _ in range(3):
            try:
                conn, _ = server.accept()
            except OSError:  # the test closed the server: it has its answer
                return
            conn.sendall(b"\x00\x00\x00\x00\xff\xff\xff\xff" * 8 + b"not dask")
            conn.close()

    threading.Thread(target=answer, daemon=True).start()
    with pytest.raises(ScenarioError, match="what answered is not a Dask scheduler"):
        workers.connect(f"tcp://127.0.0.1:{port}")
    server.close()


def test_a_file_that_is_not_an_aircraft_in_a_fleet_is_refused(tmp_path, capsys):
    other = tmp_path / "notes.toml"
    other.write_text("x = 1\n")
    fleet = f'["c172p","{other}","c172p","c172p","c172p"]'
    code, out, err, took = run(capsys, "ideal", "paper", "--set", f"formation.aircraft={fleet}")
    one_line_refusal(code, out, err, took)
    assert "formation.aircraft[1]" in err and "unknown key x" in err


def test_a_loop_of_links_as_a_scenario_or_its_base_is_exit_2(tmp_path, capsys):
    (tmp_path / "a.toml").symlink_to(tmp_path / "b.toml")
    (tmp_path / "b.toml").symlink_to(tmp_path / "a.toml")
    (tmp_path / "uses.toml").write_text('base = "a.toml"\n')
    for name in ("a.toml", "uses.toml"):
        code, out, err, took = run(capsys, "ideal", str(tmp_path / name))
        one_line_refusal(code, out, err, took)
        assert "cannot read scenario file" in err


def test_text_output_escapes_control_characters_as_json_does(tmp_path, capsys):
    path = tmp_path / "odd.toml"
    path.write_text('base = "small-signal"\nname = "odd\\u001b[2J\\nname"\n')
    code = main(["ideal", str(path), *FAST])
    out, err = capsys.readouterr()
    assert code == 0 and "\x1b" not in out and "odd\\u001b[2J\\nname" in out
    bad = tmp_path / "bad.toml"
    bad.write_text('base = "small-signal"\n[delay]\n"k\\u001b[2Jey" = 1\n')
    code, out, err, took = run(capsys, "ideal", str(bad))
    one_line_refusal(code, out, err, took)
    assert "\x1b" not in err and "\\u001b" in err


def test_bound_and_baseline_tables_are_typed_and_named(tmp_path, capsys):
    cases = {
        'scenario = "papr"\nplant = "ideal"\nmetric = "margin.delay"\nmin = 1.0\n': (
            "bound[0]: scenario: unknown scenario 'papr'"
        ),
        'scenario = "paper"\nplant = "ideal"\nmetric = "margin.warp"\nmin = 1.0\n': (
            "bound[0]: metric 'margin.warp': unknown axis 'warp'"
        ),
        'scenario = "paper"\nplant = "ideal"\naircraft = "c172p"\nmetric = "held"\nmin = 1\n': (
            "an ideal bound flies no aircraft"
        ),
        'scenario = "paper"\nplant = "ideal"\nmetric = "held"\nmin = "1"\n': (
            "bound[0]: min: expected a number, got '1'"
        ),
    }
    for row, needle in cases.items():
        path = tmp_path / "b.toml"
        path.write_text(f'[[bound]]\nwhy = "x"\n{row}')
        code, out, err, took = run(capsys, "check", "--bounds", str(path), "--out", str(tmp_path))
        one_line_refusal(code, out, err, took)
        assert f"{path}: " in err and needle in err, err
    path.write_text(
        "[baseline]\nrate_hz = 2\ntolerance_m = {ideal = 1e-6, jsbsim = 0.5}\n"
        "channel_tolerance_m = {jsbsim = 3}\n"
        '[[bound]]\nscenario = "paper"\nplant = "ideal"\nmetric = "held"\nmin = 1\nwhy = "x"\n'
    )
    code, out, err, took = run(capsys, "check", "--bounds", str(path), "--out", str(tmp_path))
    one_line_refusal(code, out, err, took)
    assert "baseline.channel_tolerance_m.jsbsim" in err


def test_a_baseline_whose_channels_are_not_its_cases_is_exit_2_before_any_run(
    tmp_path, capsys, monkeypatch
):
    case = ("paper", "ideal", "")
    stored = json.loads(chk.baseline_path(case).read_text())
    for change in ("extra", "missing"):
        series = dict(stored)
        if change == "extra":
            series["sigma_x_uav9_m"] = series["t_s"]
        else:
            series.pop("sigma_z_uav4_m")
        folder = tmp_path / change
        folder.mkdir()
        (folder / chk.baseline_path(case).name).write_text(json.dumps(series))
        monkeypatch.setattr(chk, "BASELINES", folder)
        ran: list = []
        monkeypatch.setattr(chk, "run_case", lambda *a, ran=ran, **k: ran.append(a))
        bounds = tmp_path / "b.toml"
        bounds.write_text(
            '[[bound]]\nscenario = "paper"\nplant = "ideal"\nmetric = "held"\nmin = 1\nwhy = "x"\n'
        )
        code, out, err, took = run(capsys, "check", "--bounds", str(bounds), "--out", str(folder))
        one_line_refusal(code, out, err, took)
        assert "channels are not those of its case" in err and change in err and not ran


def test_a_hand_edited_manifest_and_a_foreign_part_name_are_handled(tmp_path, capsys):
    spec, out = tmp_path / "s.toml", tmp_path / "o"
    spec.write_text(RESUME_SPEC)
    assert main(["montecarlo", str(spec), "--workers", "1", "--out", str(out)]) == 0
    (out / "part-notmine.parquet").write_bytes(b"the user's")
    (out / "part-000007-abc.parquet").write_bytes(b"not Wingman's name either")
    capsys.readouterr()
    assert main(["montecarlo", str(spec), "--workers", "1", "--out", str(out), "--resume"]) == 0
    assert (out / "part-notmine.parquet").read_bytes() == b"the user's"
    manifest = json.loads((out / "manifest.json").read_text())
    (out / "manifest.json").write_text(json.dumps({**manifest, "n": "2"}))
    capsys.readouterr()
    code, out_text, err, took = run(
        capsys, "montecarlo", str(spec), "--workers", "1", "--out", str(out), "--resume"
    )
    one_line_refusal(code, out_text, err, took)
    assert "manifest.json: n: expected an integer, got '2'" in err


def test_a_spec_reads_its_relative_base_from_its_own_folder(tmp_path, monkeypatch):
    folder = tmp_path / "specs"
    (folder / "sub").mkdir(parents=True)
    (folder / "sub" / "mine.toml").write_text('base = "small-signal"\nname = "mine"\n')
    (folder / "s.toml").write_text(
        RESUME_SPEC.replace('base = "small-signal"', 'base = "sub/mine.toml"')
    )
    monkeypatch.chdir(tmp_path)  # not the spec's folder
    spec = mc.load_spec(str(folder / "s.toml"))
    assert Path(spec.base) == folder / "sub" / "mine.toml"


def test_reproduce_alone_commands_name_the_plant_they_ran_on():
    from wingman.reports.montecarlo import reproduce_command

    ov = {"delay.tau_s": 0.25, "formation.initial_position_m": [[1.0, 2.0, 3.0]]}
    assert reproduce_command("small-signal", "ideal", "", ov).startswith("wingman ideal ")
    jsb = reproduce_command("small-signal", "jsbsim", "c172p", ov)
    assert "--aircraft c172p" in jsb and "--plant" not in jsb
    pm = reproduce_command("small-signal", "pointmass", "c172p", ov)
    args = cli.build_parser().parse_args(shlex.split(pm)[1:])  # what a shell would pass
    assert (args.command, args.plant, args.aircraft) == ("fly", "pointmass", "c172p")
    assert cli._overrides(args.set) == ov
