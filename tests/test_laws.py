"""The law interface: the paper's laws as implementations, laws users bring, bad laws refused."""

import dataclasses
import sys
import textwrap

import numpy as np
import pytest
from wingman.controllers.laws import (
    BUILTIN_LAWS,
    CoupledLaw,
    LawError,
    LawInput,
    Messages,
    build_law,
    coupled_command,
)
from wingman.validation.cli import main
from wingman.validation.loop import metrics
from wingman.validation.loop.scenario import ScenarioError, load_scenario
from wingman.validation.loop.simulate import simulate


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    """Write a module of laws into a folder on sys.path; returns a writer."""
    monkeypatch.syspath_prepend(str(tmp_path))

    def write(name: str, source: str) -> str:
        (tmp_path / f"{name}.py").write_text(textwrap.dedent(source))
        sys.modules.pop(name, None)
        return name

    return write


def step_input(rng, runs=3, n=4, per_link=False):
    shape = (runs, n, n, 6) if per_link else (runs, n, 6)
    rho, x = rng.normal(size=shape), rng.normal(size=shape)
    avail = np.ones(shape[:-1] if per_link else (runs,), dtype=bool)
    age = np.full(avail.shape, 0.2)
    own = rng.normal(size=(runs, n, 6))
    return LawInput(5, 5 / 60, own, own, own, Messages(rho, x, avail, age))


def test_the_delay_aware_law_is_eq_11():
    s = load_scenario("paper")
    law = build_law("delay_aware", s.law_setup(3))
    rng = np.random.default_rng(0)
    for per_link in (False, True):
        inp = step_input(rng, per_link=per_link)
        pi, c = s.law_setup(3).pi, s.controller
        expected = coupled_command(
            pi, c.position_gain, c.velocity_gain, inp.messages.rho, inp.messages.available
        )
        assert np.allclose(law(inp), expected, rtol=1e-12, atol=1e-14)


def test_the_predictor_propagates_each_message_over_its_age():
    s = load_scenario("paper")
    law = build_law("predictor", s.law_setup(2))
    inp = step_input(np.random.default_rng(1), runs=2)
    m = inp.messages
    predicted = m.rho.copy()
    predicted[..., :3] += 0.2 * m.rho[..., 3:]
    c = s.controller
    ref = CoupledLaw(s.law_setup(2).pi, c.position_gain, c.velocity_gain)(predicted, m.available)
    assert np.allclose(law(inp), ref)


def test_the_saturation_aware_law_keeps_direction_inside_the_authority():
    limits = {
        "along_track_max_mps2": 1.0,
        "along_track_min_mps2": -1.0,
        "lateral_mps2": 3.0,
        "vertical_up_mps2": 2.0,
        "vertical_down_mps2": 2.0,
    }
    s = load_scenario("paper")
    setup = s.law_setup(1, limits)
    plain, scaled = build_law("delay_aware", setup), build_law("saturation_aware", setup)
    inp = step_input(np.random.default_rng(2), runs=1)
    inp.x[..., 3:] = [50.0, 0.0, 0.0]  # flying east: along track = x, lateral = y, normal = z
    big = LawInput(
        inp.k,
        inp.t_s,
        inp.x,
        inp.xhat,
        inp.rho,
        Messages(
            inp.messages.rho * 100, inp.messages.x, inp.messages.available, inp.messages.age_s
        ),
    )
    u, v = plain(big), scaled(big)
    cos = (u * v).sum(-1) / np.linalg.norm(u, axis=-1) / np.linalg.norm(v, axis=-1)
    assert np.allclose(cos, 1.0)  # the same direction
    assert np.all(np.abs(v[..., 0]) <= 1.0 + 1e-12) and np.all(np.abs(v[..., 1]) <= 3 + 1e-12)
    assert np.all(np.abs(v[..., 2]) <= 2.0 + 1e-12)
    small = step_input(np.random.default_rng(3), runs=1)
    small.x[..., 3:] = [50.0, 0.0, 0.0]
    small.messages.rho[...] *= 1e-3  # well inside the authority: untouched
    assert np.array_equal(scaled(small), plain(small))


@pytest.mark.parametrize("name", sorted(BUILTIN_LAWS))
def test_every_builtin_law_flies_the_paper_scenario(name):
    run = simulate(load_scenario("paper", {"controller.law": name}))[0]
    assert run.failure is None and np.all(np.isfinite(run.x))


def test_a_law_named_module_factory_flies_and_keeps_state(user_module, capsys):
    user_module(
        "mylaws",
        """
        import numpy as np

        def factory(setup):
            gain = setup.params.get("gain", 1.0)
            unknown = set(setup.params) - {"gain"}
            if unknown:
                raise ValueError(f"unknown parameter {sorted(unknown)[0]}")
            calls = []

            def law(step):
                calls.append(step.k)  # state kept between steps
                return -gain * (0.02 * step.rho[..., :3] + 0.1 * step.rho[..., 3:])

            return law
        """,
    )
    code = main(
        [
            "ideal",
            "paper",
            "--set",
            "controller.law=mylaws:factory",
            "--set",
            "controller.params={gain = 5.0}",
            "--json",
        ]
    )
    assert code == 0, capsys.readouterr().err
    assert '"status": "ok"' in capsys.readouterr().out


@pytest.mark.parametrize(
    "law, params, needle",
    [
        ("no_such_law", "{}", "unknown law 'no_such_law'"),
        ("nomodule_xyz:factory", "{}", "cannot import nomodule_xyz"),
        ("mybad:missing", "{}", "has no missing"),
        ("mybad:not_callable", "{}", "is not callable"),
        ("mybad:wrong_signature", "{}", "its factory failed"),
        ("delay_aware", "{gain = 2}", "unknown parameter(s) gain"),
        ("mybad:wrong_shape", "{}", "returned ndarray of shape (1, 4)"),
        ("mybad:step_raises", "{}", "raised ZeroDivisionError at step 0"),
        ("mybad:exits", "{}", "its factory failed: SystemExit"),
        ("mybad:nan_at_once", "{}", "non-finite command at the first step"),
        ("mybroken:factory", "{}", "cannot import mybroken (ModuleNotFoundError"),
    ],
)
def test_bad_laws_are_exit_2_naming_the_law(user_module, capsys, law, params, needle):
    user_module(
        "mybad",
        """
        import numpy as np
        not_callable = 3
        def wrong_signature():
            return None
        def wrong_shape(setup):
            return lambda step: np.zeros((1, 4))
        def step_raises(setup):
            return lambda step: 1 / 0
        def exits(setup):
            raise SystemExit(0)
        def nan_at_once(setup):
            return lambda step: np.full(step.rho[..., :3].shape, np.nan)
        """,
    )
    user_module("mybroken", "import a_dependency_that_is_not_installed\n")
    code = main(
        ["ideal", "paper", "--set", f"controller.law={law}", "--set", f"controller.params={params}"]
    )
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err


def test_a_law_that_returns_nan_fails_the_run_with_reason_law(user_module):
    user_module(
        "nanlaw",
        """
        import numpy as np
        def factory(setup):
            return lambda step: np.full(step.rho[..., :3].shape, np.nan if step.k > 30 else 0.0)
        """,
    )
    run = simulate(load_scenario("paper", {"controller.law": "nanlaw:factory"}))[0]
    assert run.failure["reason"] == "law" and run.failure["time_s"] == pytest.approx(31 / 60)
    assert not run.verdict.held
    assert metrics.summary(run)["criterion"]["verdict"] == "failed"


def test_law_errors_are_scenario_errors():
    with pytest.raises(ScenarioError, match=r"controller\.law"):
        load_scenario("paper", {"controller.law": "nope"})
    setup = dataclasses.replace(load_scenario("paper").law_setup(1), params={"horizon_factor": 9})
    with pytest.raises(LawError, match=r"horizon_factor must be in"):
        build_law("predictor", setup)
