"""Identified inner-loop channels: the fit, and the exact delay margin with them in the loop."""

import numpy as np
import pytest
from wingman.controllers.stability import exact_delay_margin
from wingman.validation.loop.scenario import load_scenario
from wingman.validation.studies.certify import closed_loop
from wingman.validation.studies.channels import channel_margin, fit_channel, second_order_step

INSTANT = {"gain": 1.0, "w_rad_s": 2000.0, "zeta": 1.0, "dead_s": 0.0}


def test_a_fit_recovers_a_known_second_order_response_with_dead_time():
    t = np.arange(1, 361) / 60
    rng = np.random.default_rng(1)
    y = second_order_step(t, 1.05, 2.7, 0.37, 0.10) * 0.5 + rng.normal(0, 0.003, t.size)
    fit = fit_channel(t, y, 0.5)
    assert fit["gain"] == pytest.approx(1.05, rel=0.02)
    assert fit["w_rad_s"] == pytest.approx(2.7, rel=0.03)
    assert fit["zeta"] == pytest.approx(0.37, rel=0.05)
    assert fit["dead_s"] == pytest.approx(0.10, abs=0.01)


def test_an_instant_channel_gives_the_double_integrators_exact_margin():
    loop = closed_loop(load_scenario("small-signal"))
    exact, _, _ = exact_delay_margin(loop)
    got = channel_margin(loop.pi, loop.position_gain, loop.velocity_gain, {"a": INSTANT})
    assert got["margin_s"] == pytest.approx(exact, rel=1e-3)


def test_a_channels_dead_time_comes_off_the_margin_one_for_one():
    loop = closed_loop(load_scenario("small-signal"))
    exact, _, _ = exact_delay_margin(loop)
    late = {**INSTANT, "dead_s": 0.3}
    got = channel_margin(loop.pi, loop.position_gain, loop.velocity_gain, {"a": late})
    assert got["margin_s"] == pytest.approx(exact - 0.3, rel=1e-3)
