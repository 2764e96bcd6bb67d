"""A law is a guest of the loop: whatever it does at whatever step, the contract holds.

Generated laws (hypothesis) misbehave at a random step in one of the ways users' code does:
wrong shape, transposed, None, integers, a list, writing into an input, printing (from Python
and to file descriptor 1), raising, sleeping, hanging. Whatever they do: the exit code is the
contract's, stderr holds one line naming the law and the step, stdout holds nothing or exactly
one JSON object, and no law stops the loop for longer than its time budget.
"""

import json
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from wingman.controllers.laws import LawInput, Messages
from wingman.validation.cli import main
from wingman.validation.loop.guest import LawFault, LawGuard, LawTimeout
from wingman.validation.loop.scenario import load_scenario
from wingman.validation.loop.simulate import simulate

HOSTILE = """
import os
import re
import sys
import time

import numpy as np


def factory(setup):
    kind, at, arg = setup.params["kind"], int(setup.params["at"]), setup.params.get("arg")

    def law(step):
        u = -(0.02 * step.rho[..., :3] + 0.1 * step.rho[..., 3:])
        if step.k < at:
            return u
        if kind == "shape":
            return np.zeros(tuple(arg))
        if kind == "transposed":
            return np.swapaxes(u, 1, 2)
        if kind == "none":
            return None
        if kind == "ints":
            return u.astype(int)
        if kind == "list":
            return u.tolist()
        if kind == "write":
            target = step
            for name in arg.split("."):
                target = getattr(target, name)
            if target.dtype == bool:
                target[...] = ~target
            else:
                target += 1.0
        if kind == "unflag":  # around the read-only flag: only the law's own copy may change
            target = getattr(step, arg)
            target.setflags(write=True)
            target += 1.0
            if target.base is not None:
                target.base.setflags(write=True)
                target.base[...] += 1.0
        if kind == "badstr":
            class BadStr(Exception):
                def __str__(self):
                    raise RuntimeError("no message")
            raise BadStr()
        if kind == "exit" and step.k == at:  # the law kills the process it runs in
            os._exit(3)
        if kind == "print":
            print("the law says", step.k)
            os.write(1, b"the law writes to fd 1\\n")
        if kind == "raise":
            raise {"ValueError": ValueError, "ZeroDivisionError": ZeroDivisionError,
                   "SystemExit": SystemExit, "KeyboardInterrupt": KeyboardInterrupt,
                   "RuntimeError": RuntimeError}[arg]("boom")
        if kind == "sleep" and step.k == at:
            time.sleep(arg)
        if kind == "hang" and step.k == at:
            while True:
                pass
        if kind == "regex" and step.k == at:  # C code that holds the interpreter for ever
            re.match(r"(a+)+$", "a" * 60 + "b")
        if kind == "swallow" and step.k == at:
            while True:
                try:
                    while True:
                        pass
                except BaseException:
                    pass
        return u

    return law
"""
STEPS = 120  # small-signal at 60 Hz over 2 s, judged there (cap_s = horizon)
BUDGET_S = 0.4
FAST = [
    "--set",
    "simulation.horizon_s=2",
    "--set",
    "criterion.cap_s=2",
    "--set",
    "criterion.window_s=2",
    "--set",
    f"controller.law_timeout_s={BUDGET_S}",
]
ARRAYS = ("x", "xhat", "rho", "messages.rho", "messages.x", "messages.available")


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    folder = tmp_path_factory.mktemp("laws")
    (folder / "hostile.py").write_text(HOSTILE)
    sys.path.insert(0, str(folder))
    yield folder
    sys.path.remove(str(folder))
    sys.modules.pop("hostile", None)


def params(kind: str, at: int, arg=None) -> str:
    arg_toml = "" if arg is None else f", arg = {json.dumps(arg)}"
    return f'controller.params={{kind = "{kind}", at = {at}{arg_toml}}}'


BEHAVIOURS = st.one_of(
    st.tuples(
        st.just("shape"),
        st.lists(st.integers(0, 5), min_size=0, max_size=4).filter(lambda s: s != [1, 4, 3]),
    ),
    st.tuples(st.sampled_from(["transposed", "none", "ints", "list"]), st.none()),
    st.tuples(st.just("write"), st.sampled_from(ARRAYS)),
    st.tuples(st.just("print"), st.none()),
    st.tuples(
        st.just("raise"),
        st.sampled_from(
            ["ValueError", "ZeroDivisionError", "SystemExit", "KeyboardInterrupt", "RuntimeError"]
        ),
    ),
    st.tuples(st.just("sleep"), st.sampled_from([0.02, 1.0])),
    st.tuples(st.sampled_from(["hang", "regex"]), st.none()),
)


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(behaviour=BEHAVIOURS, at=st.integers(0, STEPS - 1), as_json=st.booleans())
def test_whatever_a_law_does_the_contract_holds(hostile, capfd, behaviour, at, as_json):
    kind, arg = behaviour
    argv = ["ideal", "small-signal", *FAST, "--set", "controller.law=hostile:factory"]
    argv += ["--set", params(kind, at, arg), *(["--json"] if as_json else [])]
    start = time.perf_counter()
    code = main(argv)
    took = time.perf_counter() - start
    out, err = capfd.readouterr()
    assert "Traceback" not in err and took < BUDGET_S + 3.0, (kind, err)
    fine = kind == "print" or (kind == "sleep" and arg < BUDGET_S)
    if fine:  # the run goes on; whatever the law printed is on stderr, stdout is the result
        assert code == 0, err
        if as_json:
            assert isinstance(json.loads(out), dict)
        assert "the law" not in out
        if kind == "print":
            assert "the law says" in err and "the law writes to fd 1" in err
        return
    assert code == 2 and out == "", (kind, code, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("wingman: error: "), err
    assert "controller.law 'hostile:factory'" in err and f"at step {at}" in err, err
    expected = {
        "write": f"wrote into step.{arg} at step",
        "raise": f"raised {arg} at step",
        "sleep": "controller.law_timeout_s",
        "hang": "controller.law_timeout_s",
        "regex": "controller.law_timeout_s",
    }.get(kind, "not a float array of shape (1, 4, 3)")
    assert expected in err, err


def test_a_write_into_an_input_names_the_array_and_the_step(hostile):
    s = load_scenario(
        "small-signal",
        {
            **fast(),
            "controller.law": "hostile:factory",
            "controller.params": {"kind": "write", "at": 7, "arg": "xhat"},
        },
    )
    with pytest.raises(LawFault, match=r"wrote into step\.xhat at step 7") as info:
        simulate(s)
    assert info.value.step == 7 and info.value.reason == "law"


def fast() -> dict:
    return {
        "simulation.horizon_s": 2.0,
        "criterion.cap_s": 2.0,
        "criterion.window_s": 2.0,
        "controller.law_timeout_s": BUDGET_S,
        "controller.params": {"kind": "none", "at": STEPS + 1},
    }


def test_a_law_that_hangs_in_another_thread_is_stopped_there(hostile):
    """A Dask worker runs tasks in threads: the watchdog stops the law there too."""
    s = load_scenario(
        "small-signal",
        {
            **fast(),
            "controller.law": "hostile:factory",
            "controller.params": {"kind": "hang", "at": 3},
        },
    )
    caught = []

    def run():
        try:
            simulate(s)
        except LawTimeout as exc:
            caught.append(exc)

    worker = threading.Thread(target=run)
    start = time.perf_counter()
    worker.start()
    worker.join(timeout=10)
    assert not worker.is_alive() and caught and caught[0].step == 3
    assert time.perf_counter() - start < BUDGET_S + 2.0


def test_a_law_that_swallows_every_interrupt_ends_its_process_with_exit_2(hostile):
    """The last resort: a law that never gives control back; one line, exit 2, no hang."""
    argv = [sys.executable, "-m", "wingman", "ideal", "small-signal", *FAST, "--json"]
    argv += ["--set", "controller.law=hostile:factory", "--set", params("swallow", 5)]
    env = {"PYTHONPATH": str(hostile), "PATH": "/usr/bin:/bin"}
    start = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True, timeout=60, env=env)
    assert done.returncode == 2 and done.stdout == "", done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "at step 5" in lines[0] and "did not return" in lines[0]
    assert time.perf_counter() - start < 15


@pytest.mark.parametrize("kind", ["hang", "regex"])
def test_a_monte_carlo_run_whose_law_hangs_is_a_failed_row_and_the_batch_goes_on(
    hostile, tmp_path, kind
):
    """In Python or in C code that holds the interpreter (a backtracking regular expression)."""
    from wingman.validation.studies import montecarlo as mc

    scenario = tmp_path / "hung.toml"
    scenario.write_text(
        textwrap.dedent(
            f"""
            base = "small-signal"
            [simulation]
            horizon_s = 2.0
            [criterion]
            cap_s = 2.0
            window_s = 2.0
            [controller]
            law = "hostile:factory"
            law_timeout_s = {BUDGET_S}
            params = {{kind = "{kind}", at = 10}}
            """
        )
    )
    spec = tmp_path / "spec.toml"
    spec.write_text(
        'base = "hung.toml"\nplants = ["ideal"]\nn = 3\n'
        '[[vary]]\nkey = "delay.tau_s"\ndist = "uniform"\nlow = 0.0\nhigh = 0.3\n'
    )
    start = time.perf_counter()
    mc.run_batch(mc.load_spec(str(spec)), tmp_path / "o", workers=1, progress=False)
    df = mc.read_results(tmp_path / "o")
    assert len(df) == 3 and set(df.status) == {"failed"}
    assert set(df.failure_reason) == {"law_timeout"} and not df.held.any()
    assert df.failure_detail.str.contains("at step 10").all()
    assert time.perf_counter() - start < 3 * BUDGET_S + 20


def test_the_law_budget_is_checked_at_the_door(capsys):
    code = main(["ideal", "paper", "--set", "controller.law_timeout_s=0"])
    err = capsys.readouterr().err
    assert code == 2 and "controller.law_timeout_s must be in (0, 86400] s" in err


def test_the_command_is_the_loops_own_copy():
    """A law that keeps the array it returned and changes it later changes nothing recorded."""
    kept = np.zeros((1, 4, 3))
    zeros = np.zeros((1, 4, 6))
    step = LawInput(0, 0.0, zeros, zeros, zeros, Messages(zeros, zeros, np.ones(1, bool), zeros))
    with LawGuard("test law", 5.0) as guard:
        u = guard.step(lambda s: kept, step, 1, 4)
        with pytest.raises(LawFault, match=r"wrote into step\.x"):
            guard.step(lambda s: s.x.fill(1.0), step, 1, 4)
    kept += 1.0
    assert u is not kept and not u.any() and u.dtype == np.float64
    assert not zeros.any()  # the loop's own arrays were never written


def test_a_laws_prints_in_monte_carlo_workers_stay_off_stdout(hostile, tmp_path, capfd):
    """Pool workers share the command's stdout: a law's print there would break the JSON."""
    scenario = tmp_path / "loud.toml"
    scenario.write_text(
        'base = "small-signal"\n[simulation]\nhorizon_s = 2.0\n[criterion]\ncap_s = 2.0\n'
        'window_s = 2.0\n[controller]\nlaw = "hostile:factory"\n'
        'params = {kind = "print", at = 119}\n'
    )
    spec = tmp_path / "spec.toml"
    spec.write_text('base = "loud.toml"\nplants = ["ideal"]\nn = 2\n')
    out_dir = tmp_path / "o"
    code = main(
        ["montecarlo", str(spec), "--workers", "1", "--out", str(out_dir), "--format", "json"]
    )
    out, err = capfd.readouterr()
    assert code == 0 and "the law says" in err and "the law" not in out
    assert [r["runs"] for r in json.loads(out)] == [2]
    assert (out_dir / "summary.html").exists()


def test_a_law_that_unsets_the_read_only_flag_changes_only_its_own_copy(hostile, capsys):
    base = ["ideal", "small-signal", *FAST, "--set", "controller.law=hostile:factory", "--json"]
    results = []
    for kind in ("none", "unflag"):
        for arg in ("x", "xhat", "rho"):
            at = STEPS + 1 if kind == "none" else 5
            assert main([*base, "--set", params(kind, at, arg)]) == 0
            results.append(json.loads(capsys.readouterr().out)["final_error_m"])
    assert len(set(results)) == 1, results  # the loop's own arrays were never written


def test_a_laws_exception_whose_message_fails_is_still_one_line(hostile, capfd):
    argv = ["ideal", "small-signal", *FAST, "--set", "controller.law=hostile:factory"]
    assert main([*argv, "--set", params("badstr", 3)]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "raised BadStr at step 3" in err[0], err


def test_a_law_that_kills_its_worker_is_a_failed_run_and_the_batch_goes_on(hostile, tmp_path):
    """Each lost worker breaks the pool; every run is still recorded, and the command ends 0."""
    import pandas as pd

    scenario = tmp_path / "killer.toml"
    scenario.write_text(
        'base = "small-signal"\n[simulation]\nhorizon_s = 2.0\n[criterion]\ncap_s = 2.0\n'
        'window_s = 2.0\n[controller]\nlaw = "hostile:factory"\n'
        'params = {kind = "exit", at = 5}\n'
    )
    spec = tmp_path / "spec.toml"
    spec.write_text('base = "killer.toml"\nplants = ["ideal"]\nn = 3\n')
    out_dir = tmp_path / "o"
    assert main(["montecarlo", str(spec), "--workers", "1", "--out", str(out_dir)]) == 0
    rows = pd.concat(pd.read_parquet(f) for f in out_dir.glob("*.parquet"))
    assert sorted(rows["sample"]) == [0, 1, 2]
    assert all(r.startswith("worker lost") for r in rows["failure_reason"])
