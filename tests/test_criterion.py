"""The "held" criterion: envelope growth over a late window, with the error, up to a cap."""

import math

import numpy as np
import pytest
from wingman.validation.loop import metrics
from wingman.validation.loop.criterion import envelope, growth_rate, judge
from wingman.validation.loop.scenario import CriterionSpec, load_scenario
from wingman.validation.loop.simulate import simulate

SPEC = CriterionSpec(tolerance_m=1.0, window_s=20.0, growth_tol_per_s=0.002, cap_s=180.0)


def series(rate_per_s, start_m, t_end_s=60.0, omega=0.7):
    """An oscillation of envelope ``start e^{rate t}``: errors and modal amplitude at 10 Hz."""
    t = np.arange(0.0, t_end_s + 1e-9, 0.1)
    env = start_m * np.exp(rate_per_s * t)
    sigma = np.zeros((t.size, 1, 6))
    sigma[:, 0, 0] = env * np.cos(omega * t)
    sigma[:, 0, 3] = env * (rate_per_s * np.cos(omega * t) - omega * np.sin(omega * t))
    err, amp = envelope(sigma, omega)
    return t, err, amp


def test_the_modal_amplitude_of_one_oscillation_is_its_envelope():
    t, _, amp = series(-0.05, 10.0)
    rate, se = growth_rate(t, amp)
    assert rate == pytest.approx(-0.05, abs=1e-3) and se < 1e-3
    t, err, amp = series(0.0, 3.0)
    assert np.ptp(amp) < 1e-9 and err.max() == pytest.approx(3.0, rel=1e-3)


@pytest.mark.parametrize(
    "rate, start, at_cap, verdict",
    [
        (0.004, 20.0, True, "diverging"),  # slow growth: the final error is still below start
        (0.05, 20.0, False, "diverging"),  # doubles in 14 s: settled within the window
        (0.004, 1e-3, True, "diverging"),  # within tolerance but growing: not held
        (-0.3, 20.0, False, "converged"),
        (-0.004, 20.0, True, "converging"),  # still above tolerance at the cap, decaying
        (0.0, 5.0, False, "bounded"),
    ],
)
def test_verdicts_on_synthetic_envelopes(rate, start, at_cap, verdict):
    t, err, amp = series(rate, start)
    v = judge(t, err, amp, SPEC, at_cap)
    assert v.verdict == verdict, v
    assert v.held == (verdict in ("converged", "converging"))
    if verdict in ("diverging", "converging"):
        assert v.growth_rate_per_s == pytest.approx(rate, abs=5e-4)
    if verdict == "converging":  # the time to reach the tolerance, from the fitted rate
        expected = 60.0 + math.log(SPEC.tolerance_m / err[-1]) / v.growth_rate_per_s
        assert v.predicted_within_tolerance_s == pytest.approx(expected)


def test_a_decaying_run_above_tolerance_goes_on_until_the_cap():
    t, err, amp = series(-0.004, 20.0)
    assert judge(t, err, amp, SPEC, at_cap=False) is None


def test_a_run_growing_inside_the_tolerance_or_slowly_goes_on_until_the_cap():
    for start in (1e-3, 20.0):  # inside, then above the tolerance: 8 % growth over the window
        t, err, amp = series(0.004, start)
        assert judge(t, err, amp, SPEC, at_cap=False) is None


def wandering(seed: int, trend: float) -> tuple[np.ndarray, np.ndarray]:
    """An envelope around 0.2 m that wanders (correlated noise, 5 s), with a trend (1/s)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 180.0, 0.1)
    wander = np.convolve(rng.normal(0, 1.0, t.size + 49), np.ones(50) / 50, mode="valid")
    return t, 0.2 * np.exp(0.3 * wander + trend * t)


@pytest.mark.parametrize("seed", range(5))
def test_at_the_cap_growth_inside_the_tolerance_is_judged_since_the_horizon(seed):
    # a wandering floor is converged; a slow true divergence inside the tolerance is not
    t, amp = wandering(seed, 0.0)
    assert judge(t, amp, amp, SPEC, at_cap=True, horizon_s=60.0).verdict == "converged"
    t, amp = wandering(seed, 0.006)
    v = judge(t, amp, amp, SPEC, at_cap=True, horizon_s=60.0)
    assert v.verdict == "diverging" and v.growth_rate_per_s == pytest.approx(0.006, abs=0.002)


@pytest.mark.parametrize("seed", range(5))
def test_a_wander_above_the_tolerance_is_bounded_and_a_trend_is_diverging(seed):
    # the same wander around 5 m (correlated over 5 s, a block is 2.5 s): one 20 s window can
    # show a significant slope; everything since the horizon does not, unless there is a trend
    t, amp = wandering(seed, 0.0)
    assert judge(t, 25 * amp, 25 * amp, SPEC, at_cap=True, horizon_s=60.0).verdict == "bounded"
    t, amp = wandering(seed, 0.006)
    v = judge(t, 25 * amp, 25 * amp, SPEC, at_cap=True, horizon_s=60.0)
    assert v.verdict == "diverging" and v.growth_rate_per_s == pytest.approx(0.006, abs=0.002)


def test_a_slowly_diverging_ideal_run_is_not_held_although_its_error_shrank():
    # tau = 1.9 s is past the exact margin (1.853 s); in 60 s the error does not even reach
    # half its start, which the old final-error rule called "held".
    run = simulate(load_scenario("small-signal", {"delay.tau_s": 1.9}))[0]
    err = metrics.position_error_norm(run)[run.t_s <= 60.0]
    assert err[-1].max() < 0.5 * err[0].max()
    assert run.verdict.verdict == "diverging" and not run.verdict.held
    assert 0.002 < run.verdict.growth_rate_per_s < 0.02


def test_a_run_that_settles_at_80_s_converges_when_the_cap_allows_it():
    slow = {"controller.position_gain": 0.004}
    run = simulate(load_scenario("small-signal", slow))[0]
    v = run.verdict
    assert v.verdict == "converged" and 70 < v.within_tolerance_from_s < 85
    assert v.end_time_s > 60 and run.t_s[-1] == pytest.approx(v.end_time_s)
    m = metrics.summary(run)  # the paper's metrics stay those of the 60 s horizon
    assert m["final_error_m"] > 1.1
    early = simulate(load_scenario("small-signal", {**slow, "criterion.cap_s": 60.0}))[0]
    assert early.verdict.verdict == "converging" and early.verdict.held
    assert early.verdict.predicted_within_tolerance_s > 60
    assert metrics.summary(early)["iae"] == m["iae"]


def test_a_large_limit_cycle_drifting_down_by_chance_is_not_converging():
    # 150 m of saturated oscillation whose envelope wanders (5 s correlation) with no trend: a
    # fit since the horizon can dip below -0.002 1/s by chance, which is not the decay of a
    # stable loop (a c172p run at tau = 2.27 s was "converging" at 150 m that way)
    dips, called = 0, 0
    for seed in range(200):
        t, amp = wandering(seed, 0.0)
        amp = 150.0 * (amp / 0.2) ** 5  # 1.5 in ln a instead of 0.3
        v = judge(t, amp, amp, SPEC, at_cap=True, horizon_s=60.0)
        dips += v.growth_rate_per_s < -SPEC.growth_tol_per_s
        called += v.verdict == "converging"
    assert dips >= 6 and called <= dips // 3  # the old rule called every dip converging
    t, err, amp = series(-0.004, 20.0, t_end_s=180.0)  # a clean slow decay still converges
    assert judge(t, err, amp, SPEC, at_cap=True, horizon_s=60.0).verdict == "converging"
