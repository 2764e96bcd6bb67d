"""The command line's contract at its edges: startup interrupts, conflicting options, messages."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from wingman.validation.cli import main


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_while_the_command_line_imports_is_one_line(sig):
    exe = Path(sys.executable).parent / "wingman"  # the console script of this venv
    assert exe.exists(), exe

    def as_from_a_terminal():  # a child inherits an ignored SIGINT (an xdist worker's)
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    proc = subprocess.Popen([exe, "ideal", "paper", "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=as_from_a_terminal)  # fmt: skip
    time.sleep(0.3)  # importing numpy, scipy and pandas takes longer here (1.5-2 s)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig and out == "", (proc.returncode, err)
    lines = err.strip().splitlines()  # was a traceback of the import, 8-50 lines
    assert len(lines) == 1 and lines[0].startswith("wingman: interrupted"), err


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["ideal", "paper", "--json", "--format", "csv"], "(the table) exclude each other"),
        (["ideal", "paper", "--sweep", "foo"], "--sweep expects key=v1,v2"),
        (["ideal", "paper", "--sweep", "delay.tau_s=1:0:0.2"], "stop must not be below the start"),
        (["ideal", "paper", "--sweep", "delay.tau_s=0:1:0"], "the step must be positive"),
        (["ideal", "paper", "--sweep", "delay.tau_s=0:inf:0.1"], "must be finite numbers"),
    ],
)
def test_conflicting_options_and_bad_sweeps_name_the_problem(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_a_missing_base_names_the_file_and_the_key(tmp_path, capsys):
    child = tmp_path / "child.toml"
    child.write_text('base = "nonexistent-base"\n')
    assert main(["ideal", str(child)]) == 2
    err = capsys.readouterr().err
    assert f"{child}: base = 'nonexistent-base': unknown scenario" in err


def test_check_refuses_a_junit_folder_and_a_baselines_file_at_the_door(tmp_path, capsys):
    bounds = tmp_path / "b.toml"
    bounds.write_text(
        '[[bound]]\nscenario = "no-delay"\nplant = "ideal"\nmetric = "final_error_m"\n'
        'max = 1.0\nwhy = "test"\n'
    )
    common = ["check", "--bounds", str(bounds), "--out", str(tmp_path / "o")]
    assert main([*common, "--junit", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert main([*common, "--baselines", str(bounds), "--write-baseline"]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err


SWEEP = ["ideal", "no-delay", "--set", "simulation.horizon_s=2", "--set", "criterion.cap_s=2"]
SWEEP += ["--sweep", "controller.coupling_gain=0.1,0.2,0.3"]


@pytest.mark.parametrize(
    "flags, lines",
    [
        ([], ["[3/3]"]),  # plain lines at most every 2 s: the last one always
        (["-v"], ["[1/3]", "[2/3]", "[3/3]"]),
        (["-q"], []),
    ],
)
def test_progress_is_one_mechanism_quiet_with_q_and_more_with_v(flags, lines, capsys, monkeypatch):
    monkeypatch.setattr("wingman.validation.progress.LINE_EVERY_S", 1e9)  # however slow a point
    for argv in ([*flags, *SWEEP], [*SWEEP[:1], *flags, *SWEEP[1:]]):  # before or after
        assert main(argv) == 0
        err = capsys.readouterr().err.strip().splitlines()
        assert [line.split()[0] for line in err] == lines, err
        assert all("elapsed" in line and "ETA" in line for line in err), err


def test_quiet_and_verbose_exclude_each_other(capsys):
    assert main(["ideal", "paper", "-q", "-v"]) == 2
    assert "not allowed with argument" in capsys.readouterr().err
    assert main(["-q", "ideal", "paper", "-v"]) == 2
    assert "-q/--quiet and -v/--verbose exclude each other" in capsys.readouterr().err


def test_the_eta_waits_for_a_tenth_of_the_items():
    from wingman.validation.progress import Progress

    bar = Progress(40, "run", shown=False)
    for _ in range(3):
        bar.step()
    assert bar.eta_s() is None  # 3 of 40: too few to tell
    bar.step(n=1)
    assert bar.eta_s() is not None and bar.eta_s() >= 0
    bar.step(n=36)
    assert bar.eta_s() == 0.0
