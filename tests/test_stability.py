import dataclasses
import json
import math

import numpy as np
import pytest
from scipy.linalg import expm
from wingman.aircraft.config import AuthoritySpec
from wingman.controllers.observer import DiscreteObserver, scalar_correction
from wingman.controllers.stability import (
    ClosedLoop,
    DelayLmi,
    DelaySystem,
    IntervalDelayLmi,
    LegendreDelayLmi,
    delay_system_roots,
    delayed_recursion_spectral_radius,
    discrete_axis_model,
    discrete_delay_margin,
    discrete_spectral_radius,
    exact_delay_margin,
    largest_certified,
    legendre_derivative_coefficients,
    lmi_bessel_max_tau,
    lmi_interval_max_tau,
    lmi_legendre_max_tau,
    lmi_max_tau,
    lmi_wirtinger_max_tau,
    mode_margin,
    observer_spectral_radius,
    spectral_abscissa,
    zoh_discretise,
)
from wingman.controllers.topology import Topology
from wingman.validation.cli import main
from wingman.validation.loop.plants import LimitedIdealPlant
from wingman.validation.loop.scenario import load_scenario
from wingman.validation.loop.simulate import simulate
from wingman.validation.studies.certify import closed_loop, simulated_growth_rate, stability_result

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


# --- Inner-loop lag (closed form per mode, collocation, simulation) ------------------------


def _quadratic_margin(lam, fp, fv):
    """The double-integrator crossing of the module docstring, re-derived here."""
    mag2 = abs(lam) ** 2
    w = np.sqrt(0.5 * (mag2 * fv**2 + np.sqrt(mag2**2 * fv**4 + 4 * mag2 * fp**2)))
    lead = np.arctan2(fv * w, fp)
    return min(np.mod(s * np.angle(lam) + lead, 2 * np.pi) / w for s in (1, -1)), w


@pytest.mark.parametrize("lam", [5.5, 3.0 + 2.0j, 0.7 - 0.4j])
def test_lag_zero_reproduces_the_double_integrator_closed_form(lam):
    tau, w = _quadratic_margin(lam, 0.02, 0.1)
    m = mode_margin(lam, 0.02, 0.1, lag_s=0.0)
    assert m.delay_margin_s == pytest.approx(tau, rel=1e-14)
    assert m.crossing_frequency_rad_s == pytest.approx(w, rel=1e-14)
    base = closed_loop(load_scenario("paper"))
    lagged = ClosedLoop(base.pi, base.position_gain, base.velocity_gain, 0.0)
    np.testing.assert_array_equal(lagged.m, base.m)
    np.testing.assert_array_equal(lagged.n, base.n)
    assert exact_delay_margin(lagged)[0] == exact_delay_margin(base)[0]


@pytest.mark.parametrize("lag", [1.0, 0.883])
def test_lag_margin_closed_form_against_collocation(lag):
    base = closed_loop(load_scenario("paper"))
    loop = ClosedLoop(base.pi, 0.02, 0.1, lag)
    margin, omega, modes = exact_delay_margin(loop)
    assert loop.m.shape == (12, 12)
    # the characteristic function of the critical mode vanishes on s = j w at the margin
    lam = min(modes, key=lambda m: m.delay_margin_s).eigenvalue
    s = 1j * omega
    char = s**2 * (lag * s + 1) + lam * (0.1 * s + 0.02) * np.exp(-s * margin)
    assert abs(char) < 1e-12
    assert omega**4 * (lag**2 * omega**2 + 1) == pytest.approx(
        abs(lam) ** 2 * (0.02**2 + 0.1**2 * omega**2), rel=1e-12
    )
    assert spectral_abscissa(loop, 0.99 * margin) < 0 < spectral_abscissa(loop, 1.01 * margin)
    roots = delay_system_roots(loop.m, -loop.n, margin)
    assert np.min(np.abs(roots - 1j * omega)) < 1e-8
    # the lag costs delay margin (phase lag atan(T w) at the crossing)
    assert margin < exact_delay_margin(base)[0]


def _plain_recursion_log_growth(ad, gain, delay, steps, seed=0):
    """Per-step log growth of x_{k+1} = Ad x_k - gain x_{k-d}, a plain loop with renormalising."""
    rng = np.random.default_rng(seed)
    dim = ad.shape[0]
    buf = np.zeros((steps + delay + 1, dim))
    buf[: delay + 1] = rng.standard_normal((delay + 1, dim))
    log_scale, logs = 0.0, []
    block = max(delay + 1, 200)
    for k in range(delay, delay + steps):
        buf[k + 1] = ad @ buf[k] - gain @ buf[k - delay]
        if (k + 1 - delay) % block == 0:
            scale = np.abs(buf[k + 1 - delay : k + 2]).max()
            buf[k + 1 - delay : k + 2] /= scale
            log_scale += np.log(scale)
            logs.append(log_scale)
    logs = np.array(logs)
    half = len(logs) // 2
    return (logs[-1] - logs[half]) / ((len(logs) - 1 - half) * block)


def test_lag_margin_simulated_just_below_and_above():
    lag, rate = 1.0, 300
    base = closed_loop(load_scenario("paper"))
    loop = ClosedLoop(base.pi, 0.02, 0.1, lag)
    margin, _, _ = exact_delay_margin(loop)
    # exact discretisation of [p, v, a] at a fine step, built here with scipy's expm
    a3 = np.array([[0, 1, 0], [0, 0, 1], [0, 0, -1 / lag]])
    big = np.zeros((4, 4))
    big[:3, :3], big[2, 3] = a3, 1 / lag
    e = expm(big / rate)
    ad = np.kron(np.eye(4), e[:3, :3])
    gain = np.kron(base.pi, e[:3, 3:] @ np.array([[0.02, 0.1, 0.0]]))
    rates = [
        _plain_recursion_log_growth(ad, gain, round(f * margin * rate), 400 * rate) * rate
        for f in (0.95, 1.05)
    ]
    assert rates[0] < 0 < rates[1]
    for r, f in zip(rates, (0.95, 1.05), strict=True):
        assert r == pytest.approx(
            spectral_abscissa(loop, round(f * margin * rate) / rate), abs=3e-3
        )


# --- The sampled loop (discrete margin, general recursion, observer) --------------------------


def test_discrete_margin_at_60hz_is_one_step_below_the_continuous_margin():
    loop = closed_loop(load_scenario("paper"))
    exact, _, _ = exact_delay_margin(loop)
    dm = discrete_delay_margin(loop, 1 / 60)
    assert (dm.margin_steps, dm.first_unstable_step) == (110, 111)
    assert dm.margin_s == pytest.approx(110 / 60)
    # below the continuous margin (111.16 steps), by less than the hold's half step + one step
    assert 0 < exact - dm.margin_s < 1.5 / 60
    assert np.all(dm.radii[:111] < 1) and dm.radii[111] >= 1
    assert len(dm.radii) == 112


@pytest.mark.parametrize("lag", [0.0, 1.017])
def test_discrete_radius_per_mode_equals_the_full_companion_matrix(lag):
    base = closed_loop(load_scenario("paper", CYCLE))  # complex modes
    loop = ClosedLoop(base.pi, base.position_gain, base.velocity_gain, lag)
    h = 1 / 60
    a, b, f = loop.axis_model()
    ad, bd = zoh_discretise(a, b, h)
    m_d, n_d = np.kron(np.eye(4), ad), np.kron(loop.pi, bd @ f)
    for d in (0, 7, 25):
        full = delayed_recursion_spectral_radius(m_d, [(-n_d, d)])
        assert discrete_spectral_radius(loop, h, d) == pytest.approx(full, abs=1e-10)
    # the sparse (ARPACK) route agrees with the dense one
    assert delayed_recursion_spectral_radius(m_d, [(-n_d, 40)], dense_max_dim=100) == pytest.approx(
        delayed_recursion_spectral_radius(m_d, [(-n_d, 40)]), abs=1e-9
    )


@pytest.mark.parametrize("k", [1, 5, 60])
def test_general_recursion_against_levin_may(k):
    # x_{n+1} = x_n - q x_{n-k} is stable iff 0 < q < 2 cos(k pi / (2k + 1)) (Levin & May 1976)
    q_crit = 2 * np.cos(k * np.pi / (2 * k + 1))
    one = np.eye(1)
    below = delayed_recursion_spectral_radius(one, [(-0.99 * q_crit * one, k)])
    above = delayed_recursion_spectral_radius(one, [(-1.01 * q_crit * one, k)])
    assert below < 1 < above
    assert delayed_recursion_spectral_radius(one, [(-q_crit * one, k)]) == pytest.approx(
        1, abs=1e-9
    )


def test_general_recursion_sparse_route_with_two_delays():
    # per-link delays: Pi split into the links delayed 60 steps and those delayed 80
    loop = closed_loop(load_scenario("paper", CYCLE))
    ad, bd, f = discrete_axis_model(loop, 1 / 60)
    mask = np.eye(4, dtype=bool)  # own message 60 steps late, neighbours' 80
    terms = [
        (-np.kron(np.where(mask, loop.pi, 0.0), bd @ f), 60),
        (-np.kron(np.where(mask, 0.0, loop.pi), bd @ f), 80),
    ]
    m_d = np.kron(np.eye(4), ad)
    dense = delayed_recursion_spectral_radius(m_d, terms)
    sparse = delayed_recursion_spectral_radius(m_d, terms, dense_max_dim=100)
    assert sparse == pytest.approx(dense, abs=1e-9)
    # and the plain recursion with both delays decays at that rate
    rng = np.random.default_rng(1)
    buf = np.zeros((30_081, 8))
    buf[:81] = rng.standard_normal((81, 8))
    logs = []
    for k in range(80, 30_080):
        buf[k + 1] = m_d @ buf[k] + terms[0][0] @ buf[k - 60] + terms[1][0] @ buf[k - 80]
        if (k - 79) % 400 == 0:
            scale = np.abs(buf[k - 80 : k + 2]).max()
            buf[k - 80 : k + 2] /= scale
            logs.append(np.log(scale))
    rate = np.mean(logs[len(logs) // 2 :]) / 400
    assert rate == pytest.approx(np.log(dense), abs=2e-5)


def test_discrete_recursion_decays_at_the_margin_step_and_grows_one_past_it():
    loop = closed_loop(load_scenario("paper"))
    h = 1 / 60
    ad, bd, f = discrete_axis_model(loop, h)
    m_d, n_d = np.kron(np.eye(4), ad), np.kron(loop.pi, bd @ f)
    rates = []
    for d in (110, 111):
        rate = _plain_recursion_log_growth(m_d, n_d, d, 120_000)
        assert rate == pytest.approx(np.log(discrete_spectral_radius(loop, h, d)), abs=1e-5)
        rates.append(rate)
    assert rates[0] < 0 < rates[1]


@pytest.mark.slow
def test_discrete_margin_against_the_simulation_loop():
    # validation.loop.simulate on the ideal model, delay on the grid at the margin and one past
    scenario = load_scenario("small-signal")
    loop = closed_loop(scenario)
    rates = []
    for d in (110, 111):
        rate = simulated_growth_rate(scenario, d / 60, 1500.0)
        predicted = 60 * np.log(discrete_spectral_radius(loop, 1 / 60, d))
        assert rate == pytest.approx(predicted, abs=1e-5)  # measured: within 1e-6 per s
        rates.append(rate)
    assert rates[0] < 0 < rates[1]


def test_discrete_margin_with_lag_against_a_plain_recursion():
    lag, h = 1.017, 1 / 60
    pi = closed_loop(load_scenario("paper")).pi
    loop = ClosedLoop(pi, 0.02, 0.1, lag)
    dm = discrete_delay_margin(loop, h)
    assert (dm.margin_steps, dm.first_unstable_step, dm.lag_s) == (69, 70, lag)
    assert dm.margin_s < exact_delay_margin(loop)[0] < dm.first_unstable_step * h
    again = discrete_delay_margin(ClosedLoop(pi, 0.02, 0.1), h, lag_s=lag)
    assert again.margin_steps == dm.margin_steps and again.lag_s == lag
    # the lag integrated in closed form over one hold: a(t) = u + (a0 - u) e^{-t/T}
    e = np.exp(-h / lag)
    ad = np.array([[1, h, lag * (h - lag * (1 - e))], [0, 1, lag * (1 - e)], [0, 0, e]])
    bd = np.array([[h**2 / 2 - lag * (h - lag * (1 - e))], [h - lag * (1 - e)], [1 - e]])
    gain = np.kron(pi, bd @ np.array([[0.02, 0.1, 0.0]]))
    rates = [
        _plain_recursion_log_growth(np.kron(np.eye(4), ad), gain, d, 120_000) for d in (69, 70)
    ]
    assert rates[0] < 0 < rates[1]


@pytest.mark.slow
def test_discrete_margin_with_lag_against_the_lagged_plant():
    # the lagged ideal plant of the fidelity ladder (exact lag integration, its own code)
    lag = 1.017
    scenario = load_scenario("small-signal")
    loop = ClosedLoop(closed_loop(scenario).pi, 0.02, 0.1, lag)
    dm = discrete_delay_margin(loop, 1 / 60)
    big = AuthoritySpec(1e6, -1e6, 1e6, 1e6, 1e6)
    for d, sign in ((dm.margin_steps - 3, -1), (dm.first_unstable_step + 3, 1)):
        s = dataclasses.replace(
            scenario,
            delay=dataclasses.replace(scenario.delay, tau_s=d / 60),
            simulation=dataclasses.replace(scenario.simulation, horizon_s=600.0),
        )
        run = simulate(s, lambda p: LimitedIdealPlant(p, big, lag))[0]
        err = np.linalg.norm(run.sigma.reshape(len(run.t_s), -1), axis=1)
        w, mid = len(err) // 6, len(err) // 2
        dt = run.t_s[-w:].mean() - run.t_s[mid - w : mid].mean()
        rate = np.log(err[-w:].max() / err[mid - w : mid].max()) / dt
        assert np.sign(rate) == sign
        predicted = 60 * np.log(discrete_spectral_radius(loop, 1 / 60, d))
        assert rate == pytest.approx(predicted, abs=2e-4)  # measured: within 4e-5 per s


def test_discrete_margin_reports_an_unstable_zero_delay():
    loop = closed_loop(
        load_scenario(
            "paper",
            {"controller.coupling_form": "minus_laplacian", "controller.coupling_gain": 6.0},
        )
    )
    dm = discrete_delay_margin(loop, 1 / 60, max_steps=5)
    assert dm.margin_steps is None and dm.margin_s is None and dm.first_unstable_step == 0


def test_observer_radius_closed_form_and_stepping():
    h = 1 / 60
    paper = load_scenario("paper")
    topo = paper.build_topology()
    # scalar design: e' = (I kron A2 - H kron 10 I) e, eigenvalues -10 mu(H) (A2 nilpotent)
    mu = np.linalg.eigvals(topo.observer_matrix())
    closed = np.exp(-10 * h * mu.real.min())
    assert observer_spectral_radius(topo, scalar_correction(10.0), h) == pytest.approx(closed)
    assert closed == pytest.approx(np.exp(-10 / 60))  # the paper's graph: min mu = 1
    # stepping the observer itself (leader at rest at the origin, so xhat is the error)
    ring = load_scenario("paper", CYCLE).build_topology()
    obs = DiscreteObserver(ring, scalar_correction(2.0), h)
    x = np.random.default_rng(0).standard_normal((1, 4, 6))
    logs = []
    for _ in range(3000):
        x = obs.step(x, np.zeros((1, 6)))
        norm = np.linalg.norm(x)
        logs.append(np.log(norm))
        x /= norm
    slope = np.mean(logs[1500:])
    assert np.exp(slope) == pytest.approx(
        observer_spectral_radius(ring, scalar_correction(2.0), h), rel=2e-3
    )


# --- Wirtinger and Bessel-Legendre LMIs (constant delay) -------------------------------------

BENCH_A = np.array([[-2.0, 0.0], [0.0, -0.9]])  # Seuret & Gouaisbaut 2013, Example 1
BENCH_AD = np.array([[-1.0, 0.0], [-1.0, -1.0]])


def _collocation_margin(a0, a1, lo, hi, tol=1e-4):
    """Delay at which the collocated spectral abscissa changes sign, by bisection."""
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if delay_system_roots(a0, a1, mid).real.max() < 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def test_legendre_coefficients_are_the_derivatives_of_shifted_legendre_polynomials():
    c = legendre_derivative_coefficients(4)
    u = np.linspace(0, 1, 7)
    polys = [np.polynomial.legendre.Legendre.basis(k, domain=[0, 1]) for k in range(5)]
    for k in range(5):
        expected = sum(c[k, j] * polys[j](u) for j in range(k))
        np.testing.assert_allclose(polys[k].deriv()(u), expected, atol=1e-12)


def test_published_benchmark_jensen_wirtinger_bessel_exact():
    exact = _collocation_margin(BENCH_A, BENCH_AD, 5.0, 7.0)
    assert exact == pytest.approx(6.1725, abs=1e-3)
    system = DelaySystem.plain(BENCH_A, -BENCH_AD)
    taus = {
        order: largest_certified(LegendreDelayLmi(system, order).solve, 0.1, exact, 1e-3)[0]
        for order in (0, 1, 2)
    }
    assert taus[0] == pytest.approx(4.472, abs=4e-3)  # Jensen (Gu et al., 2003)
    assert taus[1] == pytest.approx(6.059, abs=4e-3)  # Wirtinger (Seuret & Gouaisbaut, 2013)
    assert 6.059 < taus[2] <= exact  # Bessel-Legendre N = 2 (Seuret & Gouaisbaut, 2015)
    # the existing Jensen LMI (Schur form) reproduces the published value too
    jensen = DelayLmi(BENCH_A, -BENCH_AD)
    assert largest_certified(jensen.solve, 0.1, exact, 1e-3)[0] == pytest.approx(4.47, abs=5e-3)


def test_paper_wirtinger_reaches_99_percent_of_the_exact_margin():
    loop = closed_loop(load_scenario("paper"))
    exact, _, _ = exact_delay_margin(loop)
    jensen, _, _ = lmi_max_tau(loop, exact)
    wirtinger, cert, _ = lmi_wirtinger_max_tau(loop, exact)
    bessel, _, _ = lmi_bessel_max_tau(loop, exact)
    assert 0.99 * exact <= wirtinger <= exact
    assert wirtinger - 1e-3 <= bessel <= exact
    assert jensen < 0.95 * exact < wirtinger
    # order 0 (no Schur complement, per mode) and the existing Jensen LMI agree
    assert lmi_legendre_max_tau(loop, exact, order=0)[0] == pytest.approx(jensen, abs=2e-3)
    assert cert.feasible and cert.matrices["p"].shape == (16, 16)


def test_modal_certificate_passes_the_jensen_check_on_the_full_system():
    # a per-mode order-0 certificate, mapped back to rho, checked by DelayLmi's own formula
    loop = closed_loop(load_scenario("paper", CYCLE))
    system = DelaySystem.from_loop(loop)
    assert len(system.blocks) == 3  # one complex pair, two real modes
    tau = 0.5 * exact_delay_margin(loop)[0]
    res = LegendreDelayLmi(system, 0).solve(tau)
    assert res.feasible
    # V3 = tau int int R here, int int R there
    assert DelayLmi(loop.m, loop.n)._check(tau, res.p, res.q, tau * res.r)
    assert not DelayLmi(loop.m, loop.n)._check(3 * tau, res.p, res.q, 3 * tau * res.r)


def test_modal_and_full_wirtinger_lmis_agree():
    loop = closed_loop(load_scenario("paper", CYCLE))
    exact, _, _ = exact_delay_margin(loop)
    full = LegendreDelayLmi(DelaySystem.from_loop(loop, modal=False), 1)
    assert largest_certified(full.solve, 0.5 * exact, exact, 1e-3)[0] == pytest.approx(
        lmi_wirtinger_max_tau(loop, exact)[0], abs=2e-3
    )


def _random_loop(seed):
    """Seeded gains and graph: odd seeds a random digraph, even seeds a directed follower cycle
    (complex Laplacian eigenvalues) with one pinned follower; every fourth with a 0.9 s lag."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    n = 4
    while True:
        adj = np.zeros((n + 1, n + 1))
        if seed % 2 == 0:
            order = rng.permutation(n) + 1
            for i in range(n):
                adj[order[(i + 1) % n], order[i]] = 1.0
            pin = np.zeros(n)
            pin[rng.integers(n)] = 1.0
        else:
            adj[1:, 1:] = (rng.random((n, n)) < 0.4) * rng.uniform(0.5, 1.5, (n, n))
            np.fill_diagonal(adj, 0.0)
            pin = (rng.random(n) < 0.4).astype(float)
        topo = Topology(adj, pin)
        if topo.unreachable_followers():
            continue
        pi = topo.coupling_matrix(rng.uniform(1, 8, n), rng.uniform(0, 2), "plus_laplacian")
        lag = 0.9 if seed % 4 == 3 else 0.0
        loop = ClosedLoop(pi, rng.uniform(0.01, 0.05), rng.uniform(0.05, 0.3), lag)
        margin = exact_delay_margin(loop)[0]
        if margin > 0:
            return loop, margin


def test_lmis_never_certify_beyond_the_exact_margin_on_random_settings():
    complex_modes = 0
    for seed in range(20):
        loop, exact = _random_loop(seed)
        complex_modes += bool(np.abs(np.linalg.eigvals(loop.pi).imag).max() > 1e-6)
        system = DelaySystem.from_loop(loop)
        wirtinger, bessel = LegendreDelayLmi(system, 1), LegendreDelayLmi(system, 2)
        assert not wirtinger.solve(1.002 * exact).feasible, (seed, exact)
        assert not bessel.solve(1.002 * exact).feasible, (seed, exact)
        assert wirtinger.solve(0.99 * exact).feasible, (seed, exact)  # and it is tight
    assert complex_modes >= 6


# --- Interval time-varying delay -------------------------------------------------------------


def test_interval_with_equal_ends_never_exceeds_the_exact_margin():
    loop = closed_loop(load_scenario("paper"))
    exact, _, _ = exact_delay_margin(loop)
    system = DelaySystem.from_loop(loop)
    for bound in ("jensen", "wirtinger"):
        assert not IntervalDelayLmi(system, 1.01 * exact, bound).solve(1.01 * exact).feasible
        assert IntervalDelayLmi(system, 0.9 * exact, bound).solve(0.9 * exact).feasible
        # a range reaching past the exact margin contains an unstable constant delay
        assert not IntervalDelayLmi(system, 0.15, bound).solve(1.001 * exact).feasible


def test_a_fast_varying_delay_is_harder_than_a_constant_one():
    loop = closed_loop(load_scenario("paper"))
    exact, _, _ = exact_delay_margin(loop)
    tol = 1e-3
    for bound, constant in (
        ("jensen", lmi_max_tau(loop, exact)[0]),
        ("wirtinger", lmi_wirtinger_max_tau(loop, exact)[0]),
    ):
        varying, cert, _ = lmi_interval_max_tau(loop, 0.0, exact, tol, bound)
        assert 0 < varying <= constant + tol, bound
        assert cert.feasible
    # the paper's range: certified well beyond 0.25 s, below the constant-delay exact margin
    paper, _, _ = lmi_interval_max_tau(loop, 0.15, exact)
    assert 0.25 < paper < exact


def _adversarial_delay_run(h, steps_per_s=500, horizon_s=150.0):
    """x' = -x(t - tau(t)), 0 <= tau <= h, with the delay chosen each step to keep x moving the
    way it moves (the worst case behind the 3/2 theorem), and with tau = h constant."""
    d, n = round(h * steps_per_s), round(horizon_s * steps_per_s)
    dt = 1.0 / steps_per_s
    out = []
    for adversarial in (True, False):
        x = np.ones(n + d + 1)
        direction = -1.0
        for k in range(d, d + n):
            if adversarial:
                win = x[k - d : k + 1]
                past = win.max() if direction < 0 else win.min()
            else:
                past = x[k - d]
            x[k + 1] = x[k] - dt * past
            direction = -1.0 if past > 0 else 1.0
        env = np.abs(x[d:])
        q = len(env) // 4
        out.append(env[-q:].max() / env[q : 2 * q].max())
    return out


def test_interval_certificate_respects_the_three_halves_theorem():
    # x' = -x(t - tau(t)), tau(t) in [0, h]: uniformly stable for any tau(t) iff h < 3/2
    # (Myshkis; Yorke 1970), while a constant delay is stable up to pi/2.
    system = DelaySystem.plain(np.zeros((1, 1)), np.eye(1))
    for bound in ("jensen", "wirtinger"):
        lmi = IntervalDelayLmi(system, 0.0, bound)
        certified = largest_certified(lmi.solve, 0.0, np.pi / 2, 1e-3)[0]
        assert 1.3 < certified < 1.5
    # simulation: above 3/2 an adversarial delay makes x grow although tau = h would not
    grows, constant = _adversarial_delay_run(1.54)
    assert grows > 1.0 > constant
    decays, _ = _adversarial_delay_run(certified)
    assert decays < 1e-2


def test_interval_certificate_on_the_paper_loop_survives_switching_delays():
    loop = closed_loop(load_scenario("paper"))
    exact, _, _ = exact_delay_margin(loop)
    tau_max, _, _ = lmi_interval_max_tau(loop, 0.15, exact)
    rate = 120
    ad, bd, f = discrete_axis_model(loop, 1 / rate)
    m_d, n_d = np.kron(np.eye(4), ad), np.kron(loop.pi, bd @ f)
    rng = np.random.default_rng(3)
    lo, hi, n = round(0.15 * rate), math.floor(tau_max * rate), 200 * rate
    schedules = {
        "redrawn every 0.5 s": np.repeat(rng.integers(lo, hi + 1, n // 60 + 1), 60)[:n],
        "extremes every 0.1 s": np.repeat(rng.choice([lo, hi], n // 12 + 1), 12)[:n],
        "every step": rng.integers(lo, hi + 1, n),
    }
    for name, delays in schedules.items():
        x = np.zeros((n + hi + 1, 8))
        x[: hi + 1] = rng.standard_normal((hi + 1, 8))
        for k in range(hi, hi + n - 1):
            x[k + 1] = m_d @ x[k] - n_d @ x[k - delays[k - hi]]
        env = np.linalg.norm(x[hi:], axis=1)
        q = len(env) // 4
        assert env[-q:].max() < 0.1 * env[q : 2 * q].max(), name


# --- wingman stability: the new keys ---------------------------------------------------------


def _strict_json(text):
    def refuse(name):
        raise ValueError(f"non-finite JSON value {name}")

    return json.loads(text, parse_constant=refuse)


NEW_KEYS = (
    "discrete_delay_margin_s",
    "discrete_delay_margin_steps",
    "discrete_spectral_radius_at_tau",
    "observer_spectral_radius",
    "lmi_wirtinger_max_tau_s",
    "lmi_bessel_max_tau_s",
    "lmi_interval_max_tau_s",
    "lmi_interval_min_tau_s",
    "decay_rate_per_s",
)


def test_stability_json_new_keys_are_consistent(capsys):
    assert main(["stability", "paper", "--json", "--no-simulate"]) == 0
    res = _strict_json(capsys.readouterr().out)
    assert all(k in res for k in NEW_KEYS)
    exact = res["exact_delay_margin_s"]
    assert res["discrete_delay_margin_steps"] == 110
    assert res["discrete_delay_margin_s"] == pytest.approx(110 / 60)
    assert res["discrete_delay_margin_s"] < exact
    assert res["discrete_tau_steps"] == 12 and res["discrete_spectral_radius_at_tau"] < 1
    assert res["observer_spectral_radius"] == pytest.approx(np.exp(-10 / 60))
    assert res["sampled_loop_stable_at_tau"] is True
    assert res["lmi_max_tau_s"] < 0.99 * exact <= res["lmi_wirtinger_max_tau_s"] <= exact
    assert res["lmi_wirtinger_max_tau_s"] - 1e-3 <= res["lmi_bessel_max_tau_s"] <= exact
    assert res["lmi_interval_min_tau_s"] == 0.15  # the paper's range for a fixed-delay scenario
    assert 0.25 < res["lmi_interval_max_tau_s"] < exact
    assert res["lmi_interval_certifies_range"] is True
    assert res["decay_rate_per_s"] == res["spectral_abscissa"] < 0
    assert "checks" in res and "simulated_growth_rate_below_per_s" not in res["checks"]


def test_stability_result_random_delay_uses_its_range():
    res = stability_result(
        load_scenario("random-delay", {"delay.min_s": 0.2, "delay.max_s": 0.3}),
        simulate_checks=False,
    )
    assert res["lmi_interval_min_tau_s"] == 0.2
    assert res["tau_s"] == 0.3 and res["discrete_tau_steps"] == 18
    assert res["lmi_interval_certifies_range"] is True
    # one shared delay of 18 steps, checked against the companion matrix of the full loop
    loop = closed_loop(load_scenario("paper"))
    ad, bd, f = discrete_axis_model(loop, 1 / 60)
    full = delayed_recursion_spectral_radius(
        np.kron(np.eye(4), ad), [(-np.kron(loop.pi, bd @ f), 18)]
    )
    assert res["discrete_spectral_radius_at_tau"] == pytest.approx(full, abs=1e-10)


def test_stability_json_for_an_unstable_loop_is_strict(capsys):
    args = ["stability", "paper", "--json", "--no-simulate"]
    unstable = ["--set", "controller.coupling_form=minus_laplacian"]
    assert main([*args, *unstable, "--set", "controller.coupling_gain=6"]) == 0
    res = _strict_json(capsys.readouterr().out)
    assert res["discrete_delay_margin_steps"] is None and res["discrete_delay_margin_s"] is None
    assert res["discrete_spectral_radius_at_tau"] > 1
    assert res["sampled_loop_stable_at_tau"] is False
    assert res["lmi_wirtinger_max_tau_s"] == res["lmi_interval_max_tau_s"] == 0.0


def test_a_chain_is_certified_through_the_diagonal_of_its_schur_form():
    # a chain's Pi is triangular with one repeated eigenvalue: defective, no modal form. The
    # whole 10-state LMI of 5 followers took over 10 minutes; block by block it takes seconds,
    # and the blocks' roots give the spectral abscissa exactly at any size.
    small, large = (closed_loop(load_scenario("scale", {"formation.count": n})) for n in (5, 16))
    system = DelaySystem.from_loop(small)
    assert system.triangular and all(m.shape == (2, 2) for m, _ in system.blocks)
    exact = exact_delay_margin(small)[0]
    assert exact == pytest.approx(exact_delay_margin(large)[0], rel=1e-12)  # the same modes
    wirtinger = lmi_wirtinger_max_tau(small, exact)[0]
    jensen = lmi_max_tau(small, exact)[0]
    assert jensen < 0.95 * exact and 0.99 * exact <= wirtinger <= exact
    for loop in (small, large):  # independent of the certificate: roots left of the axis
        assert spectral_abscissa(loop, wirtinger) < 0 < spectral_abscissa(loop, 1.01 * exact)
