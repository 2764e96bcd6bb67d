"""Predicted against measured, mode by mode: each follower against the mode its error carries."""

import numpy as np
import pytest
from wingman.controllers.modes import fit_damped_cosine, follower_roots, upstream
from wingman.validation.loop.scenario import load_scenario
from wingman.validation.loop.simulate import simulate
from wingman.validation.studies.certify import closed_loop


def test_each_follower_carries_its_own_mode_and_those_upstream():
    loop = closed_loop(load_scenario("paper"))
    # UAV3 hears only the leader; UAV1 hears UAV3; UAV4 hears UAV1; UAV2 hears UAV4
    assert upstream(loop.pi) == [{0, 2}, {0, 1, 2, 3}, {2}, {0, 2, 3}]
    roots = follower_roots(loop, 0.2)
    assert [r["lambda"] for r in roots] == [5.5, 5.1, 6.2, 5.5]
    assert roots[1]["root"] == pytest.approx(-0.27303 + 0.19873j, abs=1e-4)  # the loop's slowest


def test_the_ideal_followers_decay_within_two_percent_of_their_modes():
    s = load_scenario("paper", {"simulation.horizon_s": 120.0, "criterion.cap_s": 120.0})
    run = simulate(s)[0]
    sigma, t = run.sigma[..., :3], run.t_s
    w = (t >= 60.0) & (t <= 120.0)
    for r in follower_roots(closed_loop(s), 0.2):
        i = r["follower"]
        comp = int(np.argmax(np.abs(sigma[w, i]).max(axis=0)))
        rate, omega = fit_damped_cosine(t[w], sigma[w, i, comp], r["root"])
        assert rate == pytest.approx(r["root"].real, rel=0.02), i
        assert omega == pytest.approx(abs(r["root"].imag), rel=0.02), i
