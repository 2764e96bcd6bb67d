import json
import math
from pathlib import Path

import numpy as np
import pytest
from wingman.validation.cli import main
from wingman.validation.loop.scenario import ScenarioError, builtin_names, load_scenario
from wingman.validation.loop.simulate import simulate

PAPER = (Path(__file__).parents[1] / "validation" / "scenarios" / "paper.toml").read_text()


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_scenario_loads_and_runs(name):
    s = load_scenario(name)
    run = simulate(s)[0]
    assert run.x.shape[1:] == (s.n_followers, 6)
    assert s.n_steps + 1 <= run.x.shape[0] <= s.max_steps + 1  # on to the cap when unclear
    assert np.all(np.isfinite(run.x))


def test_paper_scenario_encodes_section_5():
    s = load_scenario("paper")
    assert s.controller.feedback_gains == (5.2, 4.8, 5.9, 6.4)
    assert s.delay.tau_s == 0.2 and s.simulation.horizon_s == 60.0
    assert s.formation.offsets_m[3] == (-179.3, 0.0, 0.0)
    assert s.leader.position_m == (200.0, 200.0, 3000.0)
    assert s.topology.pinning == (1.0, 0.0, 0.0, 0.0)


def test_ideal_json_has_the_contract_keys(capsys):
    code, out, _ = run_cli(capsys, "ideal", "paper", "--json")
    assert code == 0
    res = json.loads(out)
    for key in (
        "scenario",
        "plant",
        "coupling_gain",
        "tau_s",
        "iae",
        "itae",
        "observer_convergence_s",
        "final_error_m",
    ):
        assert key in res
    assert set(res["iae"]) == {"x", "y", "z"} and res["plant"] == "ideal"
    assert res["final_error_m"] < 1e-3


def test_set_overrides_reach_the_run(capsys):
    args = [
        "ideal",
        "paper",
        "--json",
        "--set",
        "controller.coupling_gain=0",
        "--set",
        "controller.coupling_form=minus_adjacency",
        "--set",
        "delay.kind=fixed",
        "--set",
        "delay.tau_s=0.5",
        "--set",
        "simulation.horizon_s=20",
    ]
    code, out, _ = run_cli(capsys, *args)
    res = json.loads(out)
    assert code == 0 and res["coupling_gain"] == 0.0 and res["tau_s"] == 0.5
    assert res["coupling_form"] == "minus_adjacency"
    base = json.loads(run_cli(capsys, "ideal", "paper", "--json")[1])
    assert res["iae"] != base["iae"]


def test_sweep_runs_each_value(capsys):
    code, out, _ = run_cli(
        capsys,
        "ideal",
        "paper",
        "--json",
        "--set",
        "simulation.horizon_s=5",
        "--sweep",
        "controller.coupling_gain=0:0.3:0.1",
    )
    res = json.loads(out)
    assert code == 0 and res["values"] == [0.0, 0.1, 0.2, 0.3]
    assert [r["coupling_gain"] for r in res["results"]] == [0.0, 0.1, 0.2, 0.3]


def test_table4_prints_paper_and_ideal(capsys):
    code, out, _ = run_cli(capsys, "table4", "--json", "--set", "simulation.horizon_s=10")
    res = json.loads(out)
    assert code == 0
    assert res["paper"]["traditional"]["iae"]["x"] == 2947.45
    assert set(res["ideal"]) == {"traditional", "proposed"}


def _with(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new, 1)


BAD = {
    "unknown_key": _with(PAPER, "seed = 0", "seed = 0\nsed = 1"),
    "wrong_type": _with(PAPER, "coupling_gain = 0.3", 'coupling_gain = "high"'),
    "negative_delay": _with(PAPER, "tau_s = 0.2", "tau_s = -0.2"),
    "nan_delay": _with(PAPER, "tau_s = 0.2", "tau_s = nan"),
    "off_grid_delay": _with(PAPER, "tau_s = 0.2", "tau_s = 0.205"),
    "non_square_lambda": _with(PAPER, "[0, 0, 1, 0, 0],", "[0, 0, 1, 0],"),
    "wrong_size_lambda": _with(PAPER, "  [0, 1, 0, 0, 0],\n]", "]"),
    "gains_wrong_length": _with(PAPER, "[5.2, 4.8, 5.9, 6.4]", "[5.2, 4.8, 5.9]"),
    "zero_horizon": _with(PAPER, "horizon_s = 60.0", "horizon_s = 0.0"),
    "no_spanning_tree": _with(
        _with(PAPER, "[1, 0, 0, 0, 0],", "[0, 0, 0, 0, 0],"),
        "pinning = [1, 0, 0, 0]",
        "pinning = [0, 0, 0, 0]",
    ),
    "bad_coupling_form": _with(PAPER, '"plus_laplacian"', '"sideways"'),
    "not_toml": "this is = = not toml",
    "missing_section": _with(PAPER, "[leader]", "[leadr]"),
    "random_min_over_max": PAPER.replace(
        'kind = "fixed"', 'kind = "random"\nmin_s = 0.3\nmax_s = 0.1'
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_malformed_scenarios_exit_2_with_one_clear_line(case, tmp_path, capsys):
    path = tmp_path / f"{case}.toml"
    path.write_text(BAD[case])
    code, out, err = run_cli(capsys, "ideal", str(path), "--json")
    assert code == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("wingman: error:"), err
    assert "Traceback" not in err
    assert f"{case}.toml" in lines[0]


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["ideal", "no-such-scenario"], "unknown scenario 'no-such-scenario'"),
        (["ideal", "/nonexistent/dir/x.toml"], "cannot read scenario file"),
        (["ideal", "paper", "--set", "controller.nope=1"], "unknown key controller.nope"),
        (["ideal", "paper", "--set", "delay.kind=sometimes"], "delay.kind"),
        (["ideal", "paper", "--set", "justtext"], "--set expects"),
        (
            ["ideal", "paper", "--sweep", "controller.coupling_gain=1:0:0.1"],
            "stop must not be below",
        ),
        (["validate", "--quick", "--workers", "0"], "--workers must be in [1, 256]"),
    ],
)
def test_bad_names_and_overrides_exit_2(argv, needle, capsys):
    code, _, err = run_cli(capsys, *argv)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_error_names_the_bad_key_and_file(tmp_path):
    path = tmp_path / "typo.toml"
    path.write_text(BAD["wrong_type"])
    with pytest.raises(
        ScenarioError, match=r"typo\.toml: controller\.coupling_gain: expected a number"
    ):
        load_scenario(str(path))


def test_base_scenarios_inherit_and_override():
    s = load_scenario("traditional")
    assert s.controller.coupling_gain == 0.0 and s.controller.feedback_gains == (5.2, 4.8, 5.9, 6.4)
    assert load_scenario("random-delay").delay.kind == "random"
    assert load_scenario("gust").gust.peak_vector_mps().tolist() == [15.0, 10.0, 8.0]
    assert math.isclose(load_scenario("gust-x").gust.amplitude_mps, 15.0)
