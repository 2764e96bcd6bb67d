import json

import numpy as np
import pytest

from controllers.stability import (
    DelayLmi,
    delay_system_roots,
    exact_delay_margin,
    lmi_max_tau,
    mode_margin,
    spectral_abscissa,
)
from validation.cli import main
from validation.loop.scenario import load_scenario
from validation.studies.certify import closed_loop, stability_result

CYCLE = {  # followers in a directed ring (complex eigenvalues of L), UAV1 pinned
    "topology.adjacency": [
        [0, 0, 0, 0, 0],
        [0, 0, 0, 0, 1],
        [0, 1, 0, 0, 0],
        [0, 0, 1, 0, 0],
        [0, 0, 0, 1, 0],
    ],
    "controller.coupling_gain": 2.0,
}


@pytest.mark.parametrize("k", [0.5, 2.0])
def test_scalar_delay_equation_margin_is_pi_over_2k(k):
    margin = np.pi / (2 * k)
    a0, a1 = np.zeros((1, 1)), np.array([[-k]])
    below = delay_system_roots(a0, a1, 0.95 * margin).real.max()
    above = delay_system_roots(a0, a1, 1.05 * margin).real.max()
    assert below < 0 < above
    # the collocated roots include the exact crossing pair +-j k at tau = pi / (2k)
    roots = delay_system_roots(a0, a1, margin)
    assert np.min(np.abs(roots - 1j * k)) < 1e-8
    lmi = DelayLmi(a0, -a1)
    assert lmi.solve(0.01 / k).feasible
    assert not lmi.solve(1.01 * margin).feasible


def test_delayed_pd_double_integrator_closed_form():
    # s^2 + (s + 1) e^{-s tau} = 0: w^4 = 1 + w^2 -> w^2 = golden ratio, tau = atan(w) / w
    w = np.sqrt((1 + np.sqrt(5)) / 2)
    tau = np.arctan(w) / w
    assert tau == pytest.approx(0.90456 / 1.27202, abs=1e-5)  # by hand: atan(1.27202) = 0.90456
    m = mode_margin(1.0, position_gain=1.0, velocity_gain=1.0)
    assert m.delay_margin_s == pytest.approx(tau, rel=1e-12)
    assert m.crossing_frequency_rad_s == pytest.approx(w, rel=1e-12)
    s = 1j * w
    assert abs(s**2 + (s + 1) * np.exp(-s * tau)) < 1e-12


def test_paper_modes_are_the_feedback_gains_plus_a():
    # The paper's follower graph is acyclic, so L has only the eigenvalue 1 and Pi = Theta + aL
    # has eigenvalues K_i + a: coupling acts as a uniform gain increase.
    margin, _, modes = exact_delay_margin(closed_loop(load_scenario("paper")))
    eig = sorted(m.eigenvalue.real for m in modes)
    np.testing.assert_allclose(eig, [5.1, 5.5, 6.2, 6.7])
    assert margin == min(m.delay_margin_s for m in modes)


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"controller.coupling_gain": 0.0},
        CYCLE,
        {**CYCLE, "controller.coupling_form": "minus_adjacency"},
    ],
    ids=["paper", "traditional", "ring", "ring-minus-adjacency"],
)
def test_spectral_root_crosses_zero_at_the_exact_margin(overrides):
    loop = closed_loop(load_scenario("paper", overrides))
    margin, omega, _ = exact_delay_margin(loop)
    assert margin > 0
    assert spectral_abscissa(loop, 0.95 * margin) < 0 < spectral_abscissa(loop, 1.05 * margin)
    roots = delay_system_roots(loop.m, -loop.n, margin)
    assert np.min(np.abs(roots - 1j * omega)) < 1e-6 or np.min(np.abs(roots + 1j * omega)) < 1e-6


def test_ring_topology_has_complex_modes():
    _, _, modes = exact_delay_margin(closed_loop(load_scenario("paper", CYCLE)))
    assert max(abs(m.eigenvalue.imag) for m in modes) > 0.5


@pytest.mark.parametrize("gain", [0.0, 0.3, 1.0])
def test_lmi_bisection_is_tight_and_below_the_exact_margin(gain):
    loop = closed_loop(load_scenario("paper", {"controller.coupling_gain": gain}))
    margin, _, _ = exact_delay_margin(loop)
    tau, cert, _ = lmi_max_tau(loop, margin)
    assert cert is not None and cert.feasible and cert.status == "optimal"
    assert 0 < tau <= margin
    lmi = DelayLmi(loop.m, loop.n)
    assert lmi.solve(tau - 2e-3).feasible
    assert not lmi.solve(tau + 2e-3).feasible


def test_stability_result_simulation_decays_below_and_grows_above():
    res = stability_result(load_scenario("paper"))
    c = res["checks"]
    assert c["simulated_growth_rate_below_per_s"] < 0 < c["simulated_growth_rate_above_per_s"]
    # the simulated rates match the rightmost root to within the grid rounding of tau
    assert c["simulated_growth_rate_below_per_s"] == pytest.approx(
        c["spectral_abscissa_below"], abs=0.01
    )
    assert res["lmi_max_tau_s"] <= res["exact_delay_margin_s"]
    assert res["stable_at_tau"] and res["lmi_certifies_tau"]
    assert res["spectral_abscissa"] < 0


def test_unstable_delay_free_loop_reports_margin_zero(capsys):
    code = main(
        [
            "stability",
            "paper",
            "--json",
            "--no-simulate",
            "--set",
            "controller.coupling_form=minus_laplacian",
            "--set",
            "controller.coupling_gain=6",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["exact_delay_margin_s"] == 0.0 and out["lmi_max_tau_s"] == 0.0
    assert out["stable_at_tau"] is False
    assert any("delay-free loop is unstable" in n for n in out["notes"])
    assert out["spectral_abscissa"] > 0


def test_stability_cli_json_contract_and_traditional_variant(capsys):
    keys = (
        "exact_delay_margin_s",
        "crossing_frequency_rad_s",
        "lmi_max_tau_s",
        "norm_bound_max_tau_s",
        "spectral_abscissa",
        "stable_at_tau",
        "modes",
        "solver",
    )
    results = []
    for extra in ([], ["--set", "controller.coupling_gain=0"]):
        assert main(["stability", "paper", "--json", "--no-simulate", *extra]) == 0
        res = json.loads(capsys.readouterr().out)
        assert all(k in res for k in keys)
        assert set(res["solver"]) >= {"name", "status", "time_s"}
        results.append(res)
    # coupling raises every mode's gain, so it shortens the delay margin
    assert results[0]["exact_delay_margin_s"] < results[1]["exact_delay_margin_s"]


def test_stability_sweep(capsys):
    code = main(
        [
            "stability",
            "paper",
            "--json",
            "--no-simulate",
            "--sweep",
            "controller.coupling_gain=0,0.5",
        ]
    )
    res = json.loads(capsys.readouterr().out)
    assert code == 0 and len(res["results"]) == 2
    assert all(r["lmi_max_tau_s"] <= r["exact_delay_margin_s"] for r in res["results"])
