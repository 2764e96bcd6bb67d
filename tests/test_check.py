import json
import re
import tomllib
from pathlib import Path

import pytest
from wingman.validation.cli import main
from wingman.validation.loop.scenario import ScenarioError
from wingman.validation.studies.check import (
    DEFAULT_BOUNDS,
    baseline_key,
    baseline_path,
    check,
    compare,
    load_bounds,
)

C172P = (Path(__file__).parents[1] / "aircraft" / "c172p.toml").read_text()
GAINS = (
    "bank_p",
    "roll_rate_d",
    "load_p",
    "load_i",
    "pitch_rate_d",
    "thrust_ff",
    "thrust_p",
    "thrust_i",
    "sideslip_p",
    "lift_i",
)


def failing(result):
    return {(r["case"], r["metric"]) for r in result["bounds"] if not r["pass"]}


def run_check(capsys, *argv):
    code = main(["check", *argv])
    return code, capsys.readouterr()


def test_every_case_has_a_stored_baseline_and_every_bound_a_reason():
    bounds, baseline = load_bounds(DEFAULT_BOUNDS)
    assert baseline["tolerance_m"]["jsbsim"] > baseline["tolerance_m"]["ideal"] > 0
    for b in bounds:
        assert b.why.strip()
        assert baseline_path(b.case).exists(), b.case
    cases = {b.case for b in bounds}
    assert ("small-signal", "jsbsim", "c172p") in cases and ("paper", "ideal", "") in cases


def without_margins(tmp_path) -> Path:
    """The shipped bounds without the margin searches (several runs each), for quick checks.

    `make test` checks the whole file; these tests bite on the other bounds.
    """
    table = tomllib.loads(DEFAULT_BOUNDS.read_text())
    rows = [r for r in table["bound"] if "margin" not in r["metric"]]
    lines = [
        "[baseline]",
        f"rate_hz = {table['baseline']['rate_hz']}",
        "tolerance_m = { "
        + ", ".join(f"{k} = {v}" for k, v in table["baseline"]["tolerance_m"].items())
        + " }",
        "[baseline.channel_tolerance_m.jsbsim]",
        "sigma_z = 0.3",
    ]
    for r in rows:
        lines.append("[[bound]]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in r.items()]
    path = tmp_path / "bounds-no-margins.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_unchanged_code_passes_and_is_deterministic(tmp_path):
    bounds = without_margins(tmp_path)
    first = check(bounds, out=tmp_path / "a")
    assert first["ok"], [r for r in first["bounds"] if not r["pass"]] + first["baseline_diffs"][:5]
    second = check(bounds, out=tmp_path / "b")
    assert [r["value"] for r in first["bounds"]] == [r["value"] for r in second["bounds"]]
    assert not (tmp_path / "a").exists()  # evidence only on failure


def weak_gains() -> str:
    weak = C172P
    for key in GAINS:
        weak = re.sub(
            rf"^({key} = )([0-9.e-]+)",
            lambda m: f"{m.group(1)}{float(m.group(2)) / 3:.6g}",
            weak,
            flags=re.M,
        )
    return weak


def test_an_inner_loop_gain_cut_to_a_third_fails_the_run_bounds(tmp_path):
    path = tmp_path / "c172p.toml"
    path.write_text(weak_gains())
    bounds = without_margins(tmp_path)
    result = check(bounds, ["small-signal"], aircraft_files=[str(path)], out=tmp_path / "e")
    assert ("small-signal/jsbsim/c172p", "final_error_m") in failing(result)


@pytest.mark.slow
def test_an_inner_loop_gain_cut_to_a_third_fails(tmp_path, capsys):
    weak = C172P
    for key in GAINS:
        weak = re.sub(
            rf"^({key} = )([0-9.e-]+)",
            lambda m: f"{m.group(1)}{float(m.group(2)) / 3:.6g}",
            weak,
            flags=re.M,
        )
    path = tmp_path / "c172p.toml"
    path.write_text(weak)
    out = tmp_path / "evidence"
    code, cap = run_check(
        capsys, "--scenarios", "small-signal", "--aircraft-file", str(path), "--out", str(out)
    )
    assert code == 1
    assert re.search(r"small-signal/jsbsim/c172p\s+final_error_m.*FAIL", cap.out)
    # the margins fall too: the tail gust is not held at all, the delay margin drops to 0.18 s
    assert re.search(r"small-signal/jsbsim/c172p\s+margin.gust:tail.*FAIL", cap.out)
    assert re.search(r"small-signal/jsbsim/c172p\s+observed_delay_margin_s.*FAIL", cap.out)
    assert (out / "check.txt").exists() and (out / "small-signal-jsbsim-c172p.csv").exists()


def test_a_delay_past_the_margin_fails(tmp_path):
    bounds = without_margins(tmp_path)
    result = check(bounds, ["small-signal"], overrides={"delay.tau_s": 2.5}, out=tmp_path / "e")
    assert not result["ok"]
    assert ("small-signal/ideal", "final_error_m") in failing(result)
    assert ("small-signal/jsbsim/c172p", "final_error_m") in failing(result)


@pytest.mark.slow
def test_a_changed_aircraft_mass_fails(tmp_path):
    path = tmp_path / "c172p.toml"
    heavier = C172P.replace("payload_kg = [81.65,", "payload_kg = [181.65,").replace(
        "mass_kg = 1088.62", "mass_kg = 1188.62"
    )
    assert heavier != C172P
    path.write_text(heavier)
    result = check(scenarios=["paper"], aircraft_files=[str(path)], out=tmp_path / "e")
    # 100 kg beyond the maximum weight: the climb-limited joins take longer still
    assert ("paper/jsbsim/c172p", "final_error_m") in failing(result)
    assert ("paper/jsbsim/c172p", "settling_time_s") in failing(result)
    assert result["missing"][0].endswith(f"-{baseline_key({}, str(path))}.json")  # its own


def test_a_loop_with_less_delay_margin_fails_the_stability_boundary_bound(tmp_path):
    bounds = tmp_path / "bounds.toml"
    bounds.write_text(
        '[[bound]]\nscenario = "small-signal"\nplant = "ideal"\n'
        'metric = "margin.stability"\nmin = 1.80\nwhy = "exact margin 1.853 s"\n'
    )
    assert check(bounds, out=tmp_path / "a")["bounds"][0]["pass"]
    # f_v doubled: the exact margin drops to 1.11 s, and the scan and bisection must find it.
    result = check(bounds, overrides={"controller.velocity_gain": 0.2}, out=tmp_path / "b")
    row = result["bounds"][0]
    assert not row["pass"] and 1.0 < row["value"] < 1.3, row


def test_a_missing_baseline_is_a_failure(tmp_path, capsys):
    bounds = tmp_path / "bounds.toml"
    bounds.write_text(
        '[[bound]]\nscenario = "no-delay"\nplant = "ideal"\n'
        'metric = "final_error_m"\nmax = 1.0\nwhy = "test"\n'
    )
    code, cap = run_check(capsys, "--bounds", str(bounds), "--json", "--out", str(tmp_path))
    res = json.loads(cap.out)
    assert code == 1 and res["bounds"][0]["pass"]
    assert res["baseline_diffs"][0]["channel"] == "(missing)"


def test_compare_lists_samples_over_tolerance():
    ref = {"t_s": [0.0, 0.5, 1.0], "a": [1.0, 2.0, 3.0]}
    val = {"t_s": [0.0, 0.5, 1.0], "a": [1.0, 2.3, 3.0]}
    rows = compare(ref, val, 0.1)
    assert len(rows) == 1 and rows[0]["time_s"] == 0.5
    assert rows[0]["delta"] == pytest.approx(0.3)


def test_malformed_bounds_file_is_exit_2(tmp_path, capsys):
    bad = tmp_path / "bounds.toml"
    bad.write_text('[[bound]]\nscenario = "paper"\nplant = "moon"\nmetric = "x"\nwhy = "?"\n')
    code, cap = run_check(capsys, "--bounds", str(bad))
    assert code == 2 and "plant must be one of ideal, jsbsim, pointmass" in cap.err
    with pytest.raises(ScenarioError):
        load_bounds(tmp_path / "missing.toml")


def test_per_channel_tolerance_overrides_the_default():
    ref = {"t_s": [0.0, 1.0], "sigma_x_uav1_m": [0.0, 0.0], "sigma_z_uav1_m": [0.0, 0.0]}
    val = {"t_s": [0.0, 1.0], "sigma_x_uav1_m": [0.4, 0.0], "sigma_z_uav1_m": [0.4, 0.0]}
    rows = compare(ref, val, 0.5, {"sigma_z": 0.3})
    assert [r["channel"] for r in rows] == ["sigma_z_uav1_m"]


IDEAL_BOUND = (
    '[[bound]]\nscenario = "no-delay"\nplant = "ideal"\n'
    'metric = "final_error_m"\nmax = 1.0\nwhy = "test"\n'
)


def test_a_users_overrides_have_baselines_of_their_own_in_a_folder_of_theirs(tmp_path, capsys):
    import xml.etree.ElementTree as ET

    bounds, mine, junit = tmp_path / "b.toml", tmp_path / "mine", tmp_path / "ci" / "check.xml"
    bounds.write_text(IDEAL_BOUND)
    law = ["--bounds", str(bounds), "--set", "controller.coupling_gain=0.5", "--out", str(tmp_path)]
    # the shipped baseline of no-delay/ideal is the paper's gain: not this run's
    code, cap = run_check(capsys, *law, "--junit", str(junit))
    key = baseline_key({"controller.coupling_gain": 0.5})
    assert code == 1 and f"no-delay-ideal-{key}.json: write it with --write-baseline" in cap.out
    suite = ET.parse(junit).getroot()
    assert (suite.get("tests"), suite.get("failures")) == ("2", "1")
    # writing needs a folder of the user's: never the package's
    code, cap = run_check(capsys, *law, "--write-baseline")
    assert code == 2 and "--write-baseline needs --baselines DIR" in cap.err
    code, cap = run_check(capsys, *law, "--write-baseline", "--baselines", str(mine))
    assert code == 0 and f"wrote {mine / f'no-delay-ideal-{key}.json'}" in cap.out
    assert sorted(p.name for p in mine.glob("*.json")) == [f"no-delay-ideal-{key}.json"]
    code, cap = run_check(capsys, *law, "--baselines", str(mine), "--junit", str(junit))
    assert code == 0 and "check passed" in cap.out
    suite = ET.parse(junit).getroot()
    assert suite.get("failures") == "0"
    assert [c.get("name") for c in suite] == ["final_error_m", "baseline"]
    # another gain is another key: its baseline is missing, not compared with this one
    other = [a.replace("0.5", "0.6") for a in law]
    code, cap = run_check(capsys, *other, "--baselines", str(mine))
    assert code == 1 and "no baseline" in cap.out


def test_a_bounds_helper_asserts_a_laws_formation_in_a_users_test_suite():
    from wingman.testing import assert_bounds

    values = assert_bounds("no-delay", {"status_ok": (1, None), "final_error_m": (None, 1.0)})
    assert values["final_error_m"] < 1.0
    with pytest.raises(AssertionError, match=r"final_error_m = .*bound \[None, 0.001\]"):
        assert_bounds(
            "no-delay",
            {"final_error_m": (None, 1e-3)},
            overrides={"simulation.horizon_s": 5.0, "criterion.cap_s": 5.0},
        )
    with pytest.raises(KeyError, match="unknown metric"):
        assert_bounds("no-delay", {"iae.w": (0, 1)})
