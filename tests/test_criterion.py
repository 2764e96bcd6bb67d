"""The criterion: a stability class decided only when the interval says so, and a residual."""

import math

import numpy as np
import pytest
from wingman.validation.loop import metrics
from wingman.validation.loop.criterion import (
    FINE,
    envelope,
    growth_rate,
    held_at,
    judge,
)
from wingman.validation.loop.scenario import CriterionSpec, load_scenario
from wingman.validation.loop.simulate import simulate
from wingman.validation.studies.margins import Axis, Search

SPEC = CriterionSpec(tolerance_m=1.0, window_s=20.0, growth_tol_per_s=0.0005, cap_s=180.0)
BLOCK = SPEC.window_s / 8


def series(rate_per_s, start_m, t_end_s=60.0, omega=0.7):
    """An oscillation of envelope ``start e^{rate t}``: errors and modal amplitude at 10 Hz."""
    t = np.arange(0.0, t_end_s + 1e-9, 0.1)
    env = start_m * np.exp(rate_per_s * t)
    sigma = np.zeros((t.size, 1, 6))
    sigma[:, 0, 0] = env * np.cos(omega * t)
    sigma[:, 0, 3] = env * (rate_per_s * np.cos(omega * t) - omega * np.sin(omega * t))
    err, amp = envelope(sigma, omega)
    return t, err, amp


def sequential(t, err, amp, spec=SPEC, horizon_s=60.0):
    """Judge as the loop does: every half window from the horizon until decided or the cap."""
    for end in np.arange(horizon_s, spec.cap_s + 1e-9, 0.5 * spec.window_s):
        k = np.searchsorted(t, end + 1e-9)
        v = judge(t[:k], err[:k], amp[:k], spec, end >= spec.cap_s - 1e-9, None, horizon_s)
        if v is not None:
            return v
    raise AssertionError("the cap must decide")


def wander(seed, corr_s, sd=0.3, trend=0.0, level=5.0, t_end_s=180.0):
    """A stationary envelope around ``level`` m: log-normal noise correlated over ``corr_s``."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, t_end_s + 1e-9, 0.1)
    n = round(corr_s * 10)
    w = np.convolve(rng.normal(0, 1.0, t.size + n - 1), np.ones(n) / math.sqrt(n), "valid")
    amp = level * np.exp(sd * w + trend * t)
    return t, amp, amp


def test_the_modal_amplitude_of_one_oscillation_is_its_envelope():
    t, _, amp = series(-0.05, 10.0)
    r = growth_rate(t, amp, BLOCK)
    assert r.per_s == pytest.approx(-0.05, abs=1e-3) and r.hi_per_s - r.lo_per_s < 2e-3
    t, err, amp = series(0.0, 3.0)
    assert np.ptp(amp) < 1e-9 and err.max() == pytest.approx(3.0, rel=1e-3)


@pytest.mark.parametrize(
    "rate, start, stability, held",
    [
        (-0.3, 20.0, "converging", True),  # within FINE x the tolerance by the horizon
        (0.0, 0.5, "flat", True),  # a limit cycle inside the tolerance
        (0.0, 5.0, "flat", False),  # a limit cycle above it: stable, not held
        (0.02, 5.0, "growing", False),
        (-0.004, 20.0, "converging", False),  # decaying, still above the tolerance at the cap
    ],
)
def test_classes_and_residuals_on_clean_envelopes(rate, start, stability, held):
    t, err, amp = series(rate, start, t_end_s=180.0)
    v = sequential(t, err, amp)
    assert (v.stability, v.held) == (stability, held), v
    late = (t >= v.end_time_s - 20.0 - 1e-9) & (t <= v.end_time_s + 1e-9)
    assert v.residual_max_m == pytest.approx(err[late].max())
    if stability != "flat":
        assert v.rate.per_s == pytest.approx(rate, rel=0.02, abs=5e-4)
    lo, hi = v.rate.lo_per_s, v.rate.hi_per_s
    assert lo <= v.rate.per_s <= hi


def test_a_decaying_run_goes_on_until_it_is_within_the_fine_tolerance():
    t, err, amp = series(-0.05, 20.0, t_end_s=180.0)  # 20 m e^{-0.05 t}: 0.25 m at 88 s
    v = sequential(t, err, amp)
    assert v.stability == "converging" and v.held
    assert v.residual_max_m <= FINE * SPEC.tolerance_m and 80 <= v.end_time_s <= 120


def test_a_burst_that_falls_back_is_not_growing():
    # a flat 10 m envelope with one turbulence burst to 60 m over 60-80 s, then back
    t = np.arange(0.0, 180.0 + 1e-9, 0.1)
    amp = 10.0 * (1 + 5 * np.exp(-(((t - 75.0) / 6.0) ** 2)))
    v = sequential(t, amp, amp)
    assert v.stability == "flat" and v.residual_max_m == pytest.approx(10.0, rel=1e-3)


def test_a_limit_cycle_building_up_is_not_growing():
    """The c172x's `small-signal`: the transient dies out, then the elevator's hysteresis
    builds its 1.75 m cycle from about 30 s (+0.008 1/s) until it levels off at 77 s. Judged on
    the two windows before a check alone (no horizon), it is growing at 70 s; the loop's
    judgement, which needs two windows after the 60 s horizon, finds it flat."""
    t = np.arange(0.0, 180.0 + 1e-9, 0.1)
    amp = 20.0 * np.exp(-0.25 * t) + np.minimum(1.2 * np.exp(0.008 * np.maximum(t - 30, 0)), 1.75)
    v = sequential(t, amp, amp)
    assert v.stability == "flat" and v.residual_max_m == pytest.approx(1.75, rel=1e-3), v
    m = t <= 70.0 + 1e-9
    early = judge(t[m], amp[m], amp[m], SPEC, False)
    assert early is not None and early.stability == "growing"


def test_a_wide_interval_is_undecided_and_more_data_decide_it():
    # a flat envelope with independent noise per block: 20 s windows cannot tell +-0.0005 1/s,
    # a fit since the horizon over 120 s can
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 180.0 + 1e-9, 0.1)
    amp = 5.0 * np.exp(0.05 * np.repeat(rng.normal(size=t.size // 25 + 1), 25)[: t.size])
    w = t >= 40.0
    window = growth_rate(t[w & (t <= 60.0)], amp[w & (t <= 60.0)], BLOCK)
    assert window.trend(SPEC.growth_tol_per_s) is None  # the interval straddles the margin
    short = CriterionSpec(**{**SPEC.__dict__, "cap_s": 60.0})
    assert sequential(t, amp, amp, short).stability == "undecided"
    v = sequential(t, amp, amp)
    assert v.stability == "flat" and v.end_time_s == pytest.approx(180.0)


@pytest.mark.parametrize("corr_s", [5.0, 10.0])
def test_a_stationary_random_envelope_is_rarely_called_growing(corr_s):
    # the stated error rate: at most 5 % of stationary envelopes correlated over up to half
    # a window are called growing (the persistence rule and the correlation-aware interval;
    # independent blocks' 20 s windows alone called 24 % of them growing at 10 s)
    growing = sum(sequential(*wander(seed, corr_s)).stability == "growing" for seed in range(200))
    assert growing <= 10


@pytest.mark.parametrize("seed", range(3))
def test_a_trend_under_the_same_noise_is_growing(seed):
    v = sequential(*wander(seed, 5.0, sd=0.1, trend=0.02))
    assert v.stability == "growing" and v.rate.per_s == pytest.approx(0.02, abs=0.005)


@pytest.mark.parametrize(
    "steps, allowed",
    [(110, {"converging"}), (111, {"growing", "undecided"}), (112, {"growing"})],
)
def test_the_ideal_loop_around_its_sampled_margin(steps, allowed):
    # the loop as sampled is stable up to 110 steps (-0.0026 1/s), unstable from 111
    # (+0.0013 1/s) and 112 (+0.0052 1/s): the stability class must say so
    run = simulate(load_scenario("paper", {"delay.tau_s": steps / 60}))[0]
    assert run.verdict.stability in allowed, run.verdict.reason
    assert not run.verdict.held  # 110 steps decays too slowly to be within 1.1 m by the cap


def test_held_is_read_at_any_tolerance_from_the_stored_verdict():
    t, err, amp = series(0.0, 1.7, t_end_s=180.0)  # a 1.7 m limit cycle (the c172x's)
    v = sequential(t, err, amp).as_dict()
    assert v["verdict"] == "flat" and not v["held"]
    assert [held_at(v, k) for k in (1.1, 1.69, 1.71, 2.2)] == [False, False, True, True]
    growing = sequential(*series(0.02, 5.0, t_end_s=180.0)).as_dict()
    assert not any(held_at(growing, k) for k in (1.0, 10.0, 1e6))


def test_a_slowly_diverging_ideal_run_is_growing_although_its_error_shrank():
    # tau = 1.9 s is past the exact margin (1.853 s); in 60 s the error does not even reach
    # half its start, which a final-error rule would call held
    run = simulate(load_scenario("small-signal", {"delay.tau_s": 1.9}))[0]
    err = metrics.position_error_norm(run)[run.t_s <= 60.0]
    assert err[-1].max() < 0.5 * err[0].max()
    assert run.verdict.stability == "growing" and not run.verdict.held
    assert 0.002 < run.verdict.rate.per_s < 0.02


def test_a_run_that_settles_late_converges_when_the_cap_allows_it():
    slow = {"controller.position_gain": 0.004}
    run = simulate(load_scenario("small-signal", slow))[0]
    v = run.verdict
    assert v.stability == "converging" and v.held and 70 < v.within_tolerance_from_s < 85
    assert v.end_time_s > 60 and run.t_s[-1] == pytest.approx(v.end_time_s)
    m = metrics.summary(run)  # the paper's metrics stay those of the 60 s horizon
    assert m["final_error_m"] > 1.1
    early = simulate(load_scenario("small-signal", {**slow, "criterion.cap_s": 60.0}))[0]
    assert early.verdict.stability == "converging" and not early.verdict.held
    assert early.verdict.predicted_within_tolerance_s > 60
    assert metrics.summary(early)["iae"] == m["iae"]


def synthetic_search(held_fn, lo=0.0, hi=10.0, tol=0.05):
    """Drive a margins search with a synthetic held function; returns its row."""
    search = Search(Axis("coupling", None, lo, hi, tol), "ideal", None)
    while todo := search.ask():
        for x in todo:
            search.tell(
                x,
                [
                    {
                        "verdict": "flat",
                        "residual_max_m": 0.0 if held_fn(x) else 9.0,
                        "tolerance_m": 1.0,
                    }
                ],
            )
    return search.result()


def test_a_search_finds_every_crossing_of_a_non_monotone_axis():
    # held on 0-4.4 and 6-7, not held on 4.4-6 and from 7 (two crossings the 1.25 scan step
    # resolves; a gap narrower than the step is the scan's stated resolution)
    row = synthetic_search(lambda a: a < 4.4 or 6.0 <= a < 7.0)
    assert not row["monotone"] and len(row["crossings"]) == 3
    assert [c["kind"] for c in row["crossings"]] == ["lost", "regained", "lost"]
    (a0, b0), (a1, b1) = row["held_set"]
    assert a0 == 0.0 and 4.35 <= b0 < 4.4 and 6.0 <= a1 < 6.05 and 6.95 <= b1 < 7.0
    assert 4.35 <= row["held_up_to"] < 4.4 <= row["bracket"][1] <= 4.45  # the first crossing
    assert row["critical"] == pytest.approx(4.4, abs=0.05)
    assert row["held_set_text"].startswith("held on 0-4.3")


def test_a_monotone_axis_and_one_held_everywhere():
    row = synthetic_search(lambda a: a < 3.3)
    assert row["monotone"] and row["critical"] == pytest.approx(3.3, abs=0.05)
    assert row["held_set"] == [[0.0, row["held_up_to"]]]
    everywhere = synthetic_search(lambda a: True)
    assert everywhere["critical"] is None and everywhere["held_up_to"] == 10.0
    assert everywhere["runs"] == 9  # the scan only
    nowhere = synthetic_search(lambda a: False)
    assert nowhere["held_up_to"] is None and nowhere["held_set"] == []
