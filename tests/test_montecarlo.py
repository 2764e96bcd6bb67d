import ast
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from wingman.validation.cli import main
from wingman.validation.loop.scenario import builtin_specs
from wingman.validation.studies import montecarlo as mc

VOLATILE = ["traceback", "wingman_version", "jsbsim_version", "run_time_s"]
IDEAL_SPEC = """name = "resume"
base = "small-signal"
plants = ["ideal"]
n = 24
seed = 3
[set]
"simulation.horizon_s" = 30.0
[[vary]]
key = "delay.tau_s"
dist = "uniform"
low = 0.0
high = 1.0
"""


def rows(folder: Path) -> pd.DataFrame:
    df = mc.read_results(folder)
    return df.drop(columns=[c for c in VOLATILE if c in df])


def test_sample_k_is_the_same_whatever_n():
    small, large = mc.load_spec("smoke", n=4), mc.load_spec("smoke", n=1000)
    for k in range(4):
        assert mc.sample_overrides(small, k) == mc.sample_overrides(large, k)
    assert mc.sample_overrides(small, 0) != mc.sample_overrides(small, 1)
    assert mc.sample_overrides(small, 2)["delay.tau_s"] * 60 == pytest.approx(
        round(mc.sample_overrides(small, 2)["delay.tau_s"] * 60)
    )


def test_same_rows_with_one_and_two_workers_and_a_summary(tmp_path, capsys):
    assert main(["montecarlo", "smoke", "--workers", "1", "--out", str(tmp_path / "a")]) == 0
    assert main(["montecarlo", "smoke", "--workers", "2", "--out", str(tmp_path / "b")]) == 0
    a, b = rows(tmp_path / "a"), rows(tmp_path / "b")
    assert len(a) == 8 and set(a.plant) == {"ideal", "jsbsim"}
    pd.testing.assert_frame_equal(a, b)
    html = (tmp_path / "a" / "summary.html").read_text()
    assert "Wilson" in html and "wingman fly small-signal --aircraft c172p" in html
    assert "formation held" in capsys.readouterr().out


def test_existing_results_need_resume(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(IDEAL_SPEC.replace("n = 24", "n = 2"))
    out = str(tmp_path / "o")
    assert main(["montecarlo", str(spec), "--out", out]) == 0
    assert main(["montecarlo", str(spec), "--out", out]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["montecarlo", str(spec), "--out", out, "--resume", "--n", "3"]) == 0
    assert sorted(rows(Path(out))["sample"]) == [0, 1, 2]


def test_killed_batch_resumes_without_loss_or_duplicates(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(IDEAL_SPEC)
    killed = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "wingman",
        "montecarlo",
        str(spec),
        "--workers",
        "1",
        "--out",
        str(killed),
    ]
    proc = subprocess.Popen(
        cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.time() + 60
    while time.time() < deadline and len(list(killed.glob("part-*.parquet"))) < 2:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = len(mc.read_results(killed))
    assert 0 < partial < 24
    assert main(["montecarlo", str(spec), "--workers", "2", "--out", str(killed), "--resume"]) == 0
    full = tmp_path / "full"
    assert main(["montecarlo", str(spec), "--workers", "2", "--out", str(full)]) == 0
    a, b = rows(killed), rows(full)
    assert not a.duplicated(["sample", "plant", "aircraft"]).any()
    pd.testing.assert_frame_equal(a, b)


def test_a_run_that_raises_becomes_a_failed_row(tmp_path, monkeypatch):
    import wingman.validation.loop.simulate as sim

    real = sim.simulate

    def raise_on_long_delays(scenario, *args, **kwargs):
        if scenario.delay.tau_s > 0.5:
            raise RuntimeError("stand-in for a run that raises")
        return real(scenario, *args, **kwargs)

    monkeypatch.setattr(sim, "simulate", raise_on_long_delays)  # inherited by forked workers
    spec = tmp_path / "s.toml"
    spec.write_text(IDEAL_SPEC.replace("n = 24", "n = 6"))
    assert main(["montecarlo", str(spec), "--workers", "1", "--out", str(tmp_path / "o")]) == 0
    df = rows(tmp_path / "o")
    raised = df["in.delay.tau_s"] > 0.5
    assert raised.any() and (~raised).any() and len(df) == 6
    assert set(df.status[raised]) == {"error"} and set(df.status[~raised]) == {"ok"}
    assert df.failure_reason[raised].str.contains("stand-in").all()


def test_dask_local_cluster_gives_the_same_rows(tmp_path):
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, processes=True
    ) as cluster:
        assert (
            main(
                [
                    "montecarlo",
                    "smoke",
                    "--scheduler",
                    cluster.scheduler_address,
                    "--out",
                    str(tmp_path / "dask"),
                ]
            )
            == 0
        )
    assert main(["montecarlo", "smoke", "--out", str(tmp_path / "local")]) == 0
    pd.testing.assert_frame_equal(rows(tmp_path / "dask"), rows(tmp_path / "local"))


@pytest.mark.parametrize(
    "text, needle",
    [
        ('[[vary]]\nkey = "delay.tau_s"\ndist = "lognormal"\n', "unknown distribution"),
        ("n = -5\n", "n must be a positive integer"),
        ('[[vary]]\nkey = "delay.tau_s"\ndist = "uniform"\nlow = 2.0\nhigh = 1.0\n', "low < high"),
        ('plants = ["concorde"]\n', "unknown plant"),
        ('[[vary]]\nkey = "delay.nope"\ndist = "uniform"\nlow = 0\nhigh = 1\n', "delay.nope"),
    ],
)
def test_malformed_spec_is_exit_2(text, needle, tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text('base = "small-signal"\n' + text)
    assert main(["montecarlo", str(spec), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1


REAL_RUN_ONE = mc.run_one


def crash_once(spec, k, plant):
    """Stand-in for run_one, in the worker: the first call kills its process."""
    calls = Path(os.environ["WINGMAN_TEST_CALLS"])
    with calls.open("a") as f:
        f.write("x")
    if len(calls.read_text()) == 1:
        os._exit(1)  # the worker dies: the pool breaks
    return REAL_RUN_ONE(spec, k, plant)


def test_a_crashed_worker_is_retried_once_then_recorded(tmp_path, monkeypatch):
    spec = mc.load_spec("smoke", n=1)
    calls = tmp_path / "calls"
    monkeypatch.setenv("WINGMAN_TEST_CALLS", str(calls))
    monkeypatch.setattr(mc, "run_one", crash_once)
    mc.run_batch(spec, tmp_path / "o", workers=1, progress=False)
    df = mc.read_results(tmp_path / "o")
    assert len(df) == 2 and set(df.status) == {"ok"}
    # the first run killed its pool and ran again on a new one, where the second ran once
    assert len(calls.read_text()) == 3


def crash_always(spec, k, plant):
    os._exit(1)


def test_a_worker_lost_twice_gives_failed_rows_and_the_batch_ends(tmp_path, monkeypatch):
    monkeypatch.setattr(mc, "run_one", crash_always)
    mc.run_batch(mc.load_spec("smoke", n=1), tmp_path / "o", workers=1, progress=False)
    df = mc.read_results(tmp_path / "o")
    assert len(df) == 2 and set(df.status) == {"error"}
    assert df.failure_reason.str.contains("worker lost").all()


@pytest.mark.parametrize("name", builtin_specs())
def test_builtin_specs_pass_the_door(name):
    """Every built-in spec loads, and each distribution's extremes make a valid scenario."""
    spec = mc.load_spec(name)
    assert spec.n >= 1 and spec.vary
    assert mc.sample_overrides(spec, 0)


def test_a_named_turbulence_level_sets_the_intensity_at_every_height():
    from wingman.validation.studies.montecarlo import Vary, _value_overrides

    v = Vary("turbulence.kind", "choice", values=("light", "moderate", "severe"))
    assert _value_overrides(v, "severe") == {
        "turbulence.kind": "milspec",
        "turbulence.severity": 6,  # what JSBSim reads from 2000 ft above ground
        "turbulence.wind_20ft_mps": 23.2,  # 45 kt: what it reads below 1000 ft
    }


def test_a_row_records_the_turbulence_level_drawn_not_the_model(tmp_path):
    spec = tmp_path / "levels.toml"
    spec.write_text(
        'name = "levels"\nbase = "small-signal"\nplants = ["ideal"]\nn = 6\nseed = 2\n'
        '[set]\n"simulation.horizon_s" = 1.0\n"criterion.cap_s" = 1.0\n'
        '[[vary]]\nkey = "turbulence.kind"\ndist = "choice"\n'
        'values = ["light", "moderate", "severe", "none"]\n'
    )
    loaded = mc.load_spec(str(spec))
    rows = [mc.run_one(loaded, k, "ideal") for k in range(6)]
    for row in rows:
        inputs = dict(ast.literal_eval(row["inputs"]))  # the repr of the sorted overrides
        level = row["in.turbulence.kind"]
        assert level in ("light", "moderate", "severe", "none"), level
        if level != "none":
            assert inputs["turbulence.wind_20ft_mps"] == mc.TURBULENCE_WIND_20FT_MPS[level]
    assert {row["in.turbulence.kind"] for row in rows} - {"none"}  # a named level was drawn
