"""The built wheel installs in a fresh venv and imports as `wingman`, whatever the folder holds."""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


@pytest.mark.slow
def test_the_wheel_works_from_a_folder_with_reports_and_validation_directories(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(ROOT)],
        check=True,
    )
    (wheel,) = wheels.glob("wingman-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "-q"]
    subprocess.run([*pip, "-c", str(ROOT / "constraints.txt"), str(wheel)], check=True)
    work = tmp_path / "notebooks"
    for name in ("reports", "validation", "controllers", "aircraft"):  # names that collided
        (work / name).mkdir(parents=True)
        (work / name / "__init__.py").write_text("raise ImportError('the user folder')\n")
    out = subprocess.run(
        [str(venv / "bin" / "wingman"), "ideal", "paper", "--json"],
        cwd=work,
        capture_output=True,
        text=True,
        check=True,
    )
    assert json.loads(out.stdout)["status"] == "ok"
    api = textwrap.dedent(
        """
        import wingman
        from wingman.reports import figures
        from wingman.validation.loop import metrics
        from wingman.validation.loop.scenario import load_scenario
        from wingman.validation.loop.simulate import simulate

        from wingman.validation.loop.schema import json_schema, shipped

        run = simulate(load_scenario("paper", {"simulation.horizon_s": 30.0}))[0]
        fig = figures.error_norms(metrics.figure_series(run), None, "paper")
        assert shipped() == json_schema()  # the scenario schema is in the wheel
        print(wingman.__version__, metrics.summary(run)["criterion"]["verdict"])
        """
    )
    res = subprocess.run(
        [str(venv / "bin" / "python"), "-c", api], cwd=work, capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr
    version, verdict = res.stdout.split()
    assert version[0].isdigit() and verdict in ("converging", "flat", "undecided")
