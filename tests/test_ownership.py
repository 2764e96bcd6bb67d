"""Output folders are Wingman's only for what it writes, one writer at a time; interrupts lose
nothing that finished.

Generated folder states (hypothesis): the user's own files (``*.tmp`` among them), links at the
names Wingman writes pointing outside the folder, a linked subfolder, a dangling link, stale
temporaries of a killed writer. After a batch: nothing outside the folder changed, the user's
files are untouched, the rows are unique and complete. An interrupt at a random run keeps
every run finished before it, and ``--resume`` completes the batch to the rows an
uninterrupted one gives.
"""

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from wingman.validation.cli import main
from wingman.validation.output import owned_output
from wingman.validation.studies import montecarlo as mc
from wingman.validation.studies.workers import Interrupted, interrupts

from wingman.folders import TEMP_PREFIX, FolderLock, OutputFolder

SPEC = """name = "tiny"
base = "small-signal"
plants = ["ideal"]
n = {n}
seed = 5
[set]
"simulation.horizon_s" = {horizon}
"criterion.cap_s" = {horizon}
"criterion.window_s" = 2.0
[[vary]]
key = "delay.tau_s"
dist = "uniform"
low = 0.0
high = 0.4
"""
KEYS = ["sample", "plant", "aircraft"]
METRICS = ["sample", "final_error_m", "iae_x", "held"]


def spec_file(folder: Path, n: int, horizon_s: float = 2.0) -> Path:
    path = folder / f"tiny-{n}.toml"
    path.write_text(SPEC.format(n=n, horizon=horizon_s))
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted batch of 6 (in this process), to compare others with."""
    folder = tmp_path_factory.mktemp("reference")
    spec = mc.load_spec(str(spec_file(folder, 6)))
    mc.run_batch(spec, folder / "o", workers=0, progress=False)
    return mc.read_results(folder / "o")


def snapshot(folder: Path) -> dict[str, bytes | str]:
    """Every entry under ``folder``: file contents, link targets."""
    out = {}
    for path in sorted(folder.rglob("*")):
        key = str(path.relative_to(folder))
        out[key] = (
            f"-> {os.readlink(path)}"
            if path.is_symlink()
            else (path.read_bytes() if path.is_file() else "dir")
        )
    return out


STATES = st.fixed_dictionaries(
    {
        "user_files": st.lists(
            st.sampled_from(["notes.tmp", "keep.tmp", "mine.txt", "part-mine.parquet"]),
            unique=True,
        ),
        "links_out": st.lists(
            st.sampled_from(["manifest.json", "summary.html", ".wingman.lock"]), unique=True
        ),
        "linked_subfolder": st.booleans(),
        "dangling": st.booleans(),
        "stale": st.booleans(),
    }
)


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(state=STATES)
def test_a_batch_writes_only_its_own_files_and_never_outside(tmp_path_factory, reference, state):
    root = tmp_path_factory.mktemp("state")
    out, outside = root / "out", root / "outside"
    out.mkdir()
    outside.mkdir()
    (outside / "precious.txt").write_text("the user's")
    (outside / "figures").mkdir()
    for name in state["user_files"]:
        (out / name).write_text(f"user's {name}")
    for name in state["links_out"]:
        (out / name).symlink_to(outside / "precious.txt")
    if state["linked_subfolder"]:
        (out / "figures").symlink_to(outside / "figures", target_is_directory=True)
    if state["dangling"]:
        (out / "summary.html.old").symlink_to(outside / "nowhere")
    if state["stale"]:
        (out / f"{TEMP_PREFIX}part-000000-1.parquet.1234.abcd_123").write_text("half")
    before_outside = snapshot(outside)
    user = {n: (out / n).read_text() for n in state["user_files"]}
    spec = mc.load_spec(str(spec_file(root, 6)))
    with owned_output(out, "--out", "test batch") as folder:
        mc.run_batch(spec, folder, workers=0, progress=False)
        folder.write_text("summary.html", "<html></html>")
        folder.write_bytes("figures/a.svg", b"<svg/>")
    assert snapshot(outside) == before_outside  # nothing outside was written or removed
    assert {n: (out / n).read_text() for n in state["user_files"]} == user
    assert not [p for p in out.rglob(f"{TEMP_PREFIX}*")]  # the stale temporary is gone
    for name in ("manifest.json", "summary.html", "figures/a.svg"):
        assert (out / name).is_file() and not (out / name).is_symlink()
    df = mc.read_results(out)
    assert len(df) == 6 and not df.duplicated(KEYS).any()
    pd.testing.assert_frame_equal(df[METRICS], reference[METRICS])


def test_a_second_writer_is_refused_naming_the_holder_or_waits(tmp_path, capsys):
    out = tmp_path / "o"
    spec = spec_file(tmp_path, 2)
    out.mkdir()
    with FolderLock(out, "wingman montecarlo held-by-test"):
        code = main(["montecarlo", str(spec), "--workers", "1", "--out", str(out)])
        err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert (
        "is being written by wingman montecarlo held-by-test" in err and f"pid {os.getpid()}" in err
    )
    assert not list(out.glob("part-*"))
    lock = FolderLock(out, "holder")
    lock.__enter__()
    threading.Timer(0.5, lock.__exit__, (None, None, None)).start()
    start = time.perf_counter()
    code = main(["montecarlo", str(spec), "--workers", "1", "--out", str(out), "--wait"])
    assert code == 0 and time.perf_counter() - start >= 0.5
    assert len(mc.read_results(out)) == 2


def test_two_batches_started_at_once_into_one_folder(tmp_path):
    """The corpus's case: both exited 0 with every row stored twice. Now one writes."""
    out, spec = tmp_path / "o", spec_file(tmp_path, 4)
    argv = [sys.executable, "-m", "wingman", "montecarlo", str(spec), "--workers", "1"]
    procs = [
        subprocess.Popen([*argv, "--out", str(out)], stderr=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    results = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes in ([0, 0], [0, 2]), results  # one after the other, or one refused
    for code, err in results:
        if code == 2:
            assert "is being written by" in err or "already holds results" in err, err
    df = mc.read_results(out)
    assert len(df) == 4 and not df.duplicated(KEYS).any()
    parts = pd.concat([pd.read_parquet(p) for p in out.glob("part-*.parquet")])
    assert not parts.duplicated(KEYS).any()  # unique in the parts, not only after reading


@settings(
    max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(at=st.integers(1, 6))
def test_an_interrupt_at_any_run_keeps_every_finished_run(tmp_path_factory, reference, at):
    root = tmp_path_factory.mktemp("interrupted")
    spec = mc.load_spec(str(spec_file(root, 6)))
    calls = []
    real = mc.run_one

    def run_one(spec, k, plant):
        calls.append(k)
        if len(calls) == at:  # a real SIGINT to this process, in the middle of run `at`
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
        return real(spec, k, plant)

    mc.run_one = run_one
    try:
        with interrupts(), pytest.raises(Interrupted) as info:
            mc.run_batch(spec, root / "o", workers=0, progress=False)
    finally:
        mc.run_one = real
    assert info.value.exit_code == 130
    assert info.value.kept == f"{at - 1} of 6 runs stored in {root / 'o'}"
    kept = mc.read_results(root / "o")
    samples = sorted(kept["sample"]) if len(kept) else []
    assert samples == list(range(at - 1))  # every finished run, nothing else
    mc.run_batch(spec, root / "o", workers=0, resume=True, progress=False)
    df = mc.read_results(root / "o")
    assert not df.duplicated(KEYS).any()
    pd.testing.assert_frame_equal(df[METRICS], reference[METRICS])


@pytest.mark.parametrize(
    "sig",
    [signal.SIGINT, pytest.param(signal.SIGTERM, marks=pytest.mark.slow)],
    ids=["SIGINT", "SIGTERM"],
)
def test_a_signal_ends_a_pool_batch_within_seconds_and_keeps_what_finished(tmp_path, sig):
    """A 64-run batch on 2 workers: the signal comes after its first part (about 2 s left)."""
    out, spec = tmp_path / "o", spec_file(tmp_path, 64, horizon_s=5.0)
    argv = [sys.executable, "-m", "wingman", "montecarlo", str(spec), "--workers", "2"]
    proc = subprocess.Popen([*argv, "--out", str(out)], stderr=subprocess.PIPE, text=True)
    deadline = time.perf_counter() + 60
    while not list(out.glob("part-*.parquet")) and time.perf_counter() < deadline:
        time.sleep(0.05)  # the first part: the pool is running
    start = time.perf_counter()
    proc.send_signal(sig)
    code = proc.wait(timeout=30)
    took = time.perf_counter() - start
    err = proc.stderr.read()
    last = err.strip().splitlines()[-1]
    kept = mc.read_results(out)
    assert code == 128 + sig and took < 3.0, (code, took, err)
    stored = re.search(r"interrupted \(SIG\w+\): (\d+) of 64 runs stored", last)
    assert stored and int(stored[1]) == len(kept) >= 4, last
    assert f"resume with: wingman montecarlo {spec} --workers 2 --out {out} --resume" in last
    assert not kept.duplicated(KEYS).any()  # (--resume after an interrupt: the property above)
    assert not [p for p in out.iterdir() if p.name.startswith(TEMP_PREFIX)]


def test_a_second_signal_while_stopping_ends_the_batch_with_the_first_ones_code(tmp_path):
    """Ctrl-C twice: never a death by signal, nothing half written, no row twice."""
    out, spec = tmp_path / "o", spec_file(tmp_path, 64, horizon_s=5.0)
    argv = [sys.executable, "-m", "wingman", "montecarlo", str(spec), "--workers", "2"]
    proc = subprocess.Popen([*argv, "--out", str(out)], stderr=subprocess.PIPE, text=True)
    deadline = time.perf_counter() + 60
    while not list(out.glob("part-*.parquet")) and time.perf_counter() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    code = proc.wait(timeout=30)
    err = proc.stderr.read()
    assert code == 130, err
    assert "wingman: interrupted" in err.strip().splitlines()[-1]
    assert not mc.read_results(out).duplicated(KEYS).any()
    assert not [p for p in out.iterdir() if p.name.startswith(TEMP_PREFIX)]


def test_an_outputfolder_refuses_names_that_leave_it(tmp_path):
    folder = OutputFolder(tmp_path / "o")
    for name in ("../escape.txt", "/etc/passwd"):
        with pytest.raises(OSError, match="not a name inside"):
            folder.write_text(name, "x")
    assert not (tmp_path / "escape.txt").exists()
