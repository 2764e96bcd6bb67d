"""Eq. 26-27 over every certificate: its range at the paper's delay, against the exact margin."""

import pytest
from wingman.controllers.norm_bound import norm_bound_range
from wingman.controllers.stability import exact_delay_margin, lmi_max_tau, norm_bound_max_tau
from wingman.validation.loop.scenario import load_scenario
from wingman.validation.studies.certify import closed_loop


def test_the_norm_bound_depends_on_the_certificate_and_is_no_stability_test():
    loop = closed_loop(load_scenario("paper"))
    exact, _, _ = exact_delay_margin(loop)
    rng = norm_bound_range(loop, 0.2)
    # the bound of the LMI search's own certificate lies inside the range; the range's top
    # exceeds the exact margin (1.853 s): the condition admits delays the loop does not survive
    _, best, _ = lmi_max_tau(loop, exact)
    strict = norm_bound_max_tau(loop, best.q, best.r)
    assert rng["min_s"] < strict < rng["max_s"]
    assert rng["max_s"] > exact
    assert rng["max_s"] == pytest.approx(2.17, abs=0.02)
