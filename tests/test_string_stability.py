"""String stability: each hop's peak gain, the margin, and the chain's amplification."""

import numpy as np
import pytest
from wingman.controllers.string_stability import (
    cascade_peak,
    chain_path,
    hop_response,
    hops,
    string_stability,
)
from wingman.validation.loop.scenario import load_scenario
from wingman.validation.studies.certify import closed_loop
from wingman.validation.studies.validate import task_string


@pytest.fixture(scope="module")
def scale():
    return closed_loop(load_scenario("scale"))


def one_hop_in_time(pi_ii, pi_ij, tau_s, omega, fp=0.02, fv=0.1, dt=1e-3, periods=60):
    """A receiver driven by a sender's sinusoidal error, integrated in time (a second route).

    ``e'' = -(fp e + fv e')(t - tau) Pi_ii - (fp s + fv s')(t - tau) Pi_ij`` with
    ``s = sin(omega t)``; returns the steady amplitude ratio |e| / |s|.
    """
    n = int(periods * 2 * np.pi / omega / dt)
    lag = round(tau_s / dt)
    t = np.arange(n) * dt
    src = pi_ij * (fp * np.sin(omega * t) + fv * omega * np.cos(omega * t))
    p = np.zeros(n)
    v = np.zeros(n)
    for k in range(n - 1):
        j = k - lag
        own = pi_ii * (fp * p[j] + fv * v[j]) if j >= 0 else 0.0
        a = -own - (src[j] if j >= 0 else 0.0)
        v[k + 1] = v[k] + a * dt
        p[k + 1] = p[k] + v[k + 1] * dt
    tail = p[n // 2 :]
    return 0.5 * (tail.max() - tail.min())


def test_the_hop_gain_is_what_a_time_integration_of_one_hop_shows(scale):
    i, j = 1, 0
    tau, omega = 1.9, 0.6364  # near the peak at 1.9 s
    closed = abs(hop_response(scale, i, j, tau, np.array([omega]))[0])
    measured = one_hop_in_time(scale.pi[i, i], scale.pi[i, j], tau, omega)
    assert measured == pytest.approx(closed, rel=0.02)


def test_the_chain_of_scale_amplifies_as_measured_by_hand(scale):
    # per hop 0.69 at 1.9 s, 2.02 at 2.0 s and 23.4 at 2.05 s (the exact margin is 2.055 s)
    for tau, expected in ((1.9, 0.691), (2.0, 2.017), (2.05, 23.39)):
        assert max(h.peak_gain for h in hops(scale, tau)) == pytest.approx(expected, rel=2e-3)
    path = chain_path(scale)
    assert path == list(range(16))
    assert cascade_peak(scale, 2.0, path)[0] == pytest.approx(2.017**15, rel=0.02)


def test_the_string_stability_margin_lies_below_the_exact_margin(scale):
    res = string_stability(scale, 2.0548)
    lo, hi = res["bracket"]
    assert res["monotone"] and 1.9 < lo < hi < 2.0 and hi - lo <= 1e-3
    assert all(h.string_stable for h in hops(scale, lo))
    assert not all(h.string_stable for h in hops(scale, hi))


@pytest.mark.parametrize("tau_s", [1.9, 2.0])
def test_a_transient_down_the_chain_is_predicted_by_the_linear_cascade(tau_s):
    # only the first follower starts off its slot; its error through the cascade of the
    # continuous model against the last follower's error on the sampled loop
    res = task_string(tau_s)
    assert res["predicted_l2_gain"] == pytest.approx(res["measured_l2_gain"], rel=0.4)
    assert res["measured_l2_gain"] <= res["peak_gain_bound"]  # the certificate bounds it
