import numpy as np
import pytest
from wingman.controllers.delay import DelayLine, delay_steps, random_delay_steps
from wingman.controllers.laws import CoupledLaw, coupled_command
from wingman.validation.loop.scenario import load_scenario
from wingman.validation.loop.simulate import simulate


def test_delay_line_delivers_exactly_what_was_sent_d_steps_earlier():
    rng = np.random.default_rng(7)
    runs, agents, width = 2, 3, 4
    sent = rng.normal(size=(40, runs, agents, width))
    line = DelayLine(runs, agents, width, max_delay_steps=9)
    for k in range(40):
        line.push(k, sent[k])
        steps = rng.integers(0, 10, size=(runs, agents, agents))
        values, available = line.read(k, steps)
        for r in range(runs):
            for i in range(agents):
                for j in range(agents):
                    src = k - steps[r, i, j]
                    assert available[r, i, j] == (src >= 0)
                    if src >= 0:
                        np.testing.assert_array_equal(values[r, i, j], sent[src, r, j])


@pytest.mark.parametrize("runs", [1, 3], ids=["one run (scalar path)", "batch"])
@pytest.mark.parametrize("prehistory", [False, True])
def test_delay_line_with_one_delay_per_run(runs, prehistory):
    rng = np.random.default_rng(11)
    sent = rng.normal(size=(30, runs, 2, 3))
    line = DelayLine(runs, 2, 3, max_delay_steps=6, prehistory=prehistory)
    for k in range(30):
        line.push(k, sent[k])
        steps = rng.integers(0, 7, size=runs)
        values, available = line.read(k, steps)
        for r in range(runs):
            src = k - steps[r]
            assert available[r] == (src >= 0 or prehistory)
            if available[r]:
                np.testing.assert_array_equal(values[r], sent[max(src, 0), r])
        values[:] = np.nan  # what was read is a copy: the line is unchanged
    with pytest.raises(ValueError):
        line.read(29, np.full(runs, 7))


def test_coupled_law_operator_equals_eq_11():
    rng = np.random.default_rng(5)
    pi = rng.normal(size=(4, 4))
    law = CoupledLaw(pi, 0.02, 0.1)
    for runs in (1, 3):
        rho = rng.normal(size=(runs, 4, 6))
        available = np.arange(runs) != 1
        np.testing.assert_allclose(
            law(rho, available), coupled_command(pi, 0.02, 0.1, rho, available), atol=1e-14
        )
    own, first, yes = rng.normal(size=(1, 4, 6)), rho[:1], available[:1]
    np.testing.assert_array_equal(
        law(first, yes, own), coupled_command(pi, 0.02, 0.1, first, yes, own)
    )


def test_delay_line_prehistory_returns_first_message():
    line = DelayLine(1, 1, 1, 5, prehistory=True)
    line.push(0, np.array([[[3.0]]]))
    values, available = line.read(0, np.full((1, 1, 1), 5))
    assert available.all() and values.item() == 3.0


def test_delay_line_refuses_out_of_range_delays_and_gaps():
    line = DelayLine(1, 1, 1, 3)
    line.push(0, np.zeros((1, 1, 1)))
    with pytest.raises(ValueError):
        line.read(0, np.full((1, 1, 1), 4))
    with pytest.raises(ValueError):
        line.push(2, np.zeros((1, 1, 1)))


def test_delay_steps_grid():
    assert delay_steps(0.2, 60) == 12
    for bad in (-0.1, float("nan"), 0.205):
        with pytest.raises(ValueError):
            delay_steps(bad, 60)


def test_random_delay_is_in_range_piecewise_constant_and_seeded():
    rngs = [np.random.default_rng(s) for s in (1, 2)]
    table = random_delay_steps(rngs, 0.15, 0.25, 30, 3601, 60)
    assert table.shape == (3601, 2)
    assert table.min() >= 9 and table.max() <= 15
    blocks = table[:3600].reshape(120, 30, 2)
    assert (blocks == blocks[:, :1]).all()
    assert len(np.unique(table[:, 0])) >= 5


def test_random_delay_run_is_reproducible_per_seed():
    s = load_scenario("random-delay", {"simulation.horizon_s": 10.0})
    a, b, c = simulate(s, seeds=[3, 3, 4])
    np.testing.assert_array_equal(a.tau_s, b.tau_s)
    np.testing.assert_array_equal(a.x, b.x)
    assert not np.array_equal(a.tau_s, c.tau_s)
    again = simulate(s, seeds=[3])[0]
    np.testing.assert_array_equal(a.x, again.x)


def test_command_is_zero_before_the_first_message():
    run = simulate(load_scenario("paper", {"simulation.horizon_s": 1.0}))[0]
    first = run.t_s.searchsorted(0.2 - 1e-9)
    assert np.all(run.u_mps2[:first] == 0)
    assert np.abs(run.u_mps2[first]).max() > 0


def test_delay_aware_law_has_no_steady_error_and_delay_unaware_has_v_tau():
    aware = simulate(load_scenario("paper"))[0]
    unaware = simulate(load_scenario("delay-unaware"))[0]
    v_tau = 50.0 * 0.2
    assert np.abs(aware.sigma[-1, :, :3]).max() < 1e-3
    # Along the leader's velocity (x), the unaware follower trails by about V * tau.
    np.testing.assert_allclose(unaware.sigma[-1, :, 0], -v_tau, rtol=0.1)
    assert np.abs(unaware.sigma[-1, :, 1:3]).max() < 1e-3


def test_per_link_delays_equal_to_a_global_one_give_the_same_run():
    extra = [[0.1] * 4 for _ in range(4)]
    per_link = simulate(load_scenario("paper", {"delay.tau_s": 0.1, "delay.link_extra_s": extra}))[
        0
    ]
    global_ = simulate(load_scenario("paper", {"delay.tau_s": 0.2}))[0]
    np.testing.assert_allclose(per_link.x, global_.x, rtol=0, atol=1e-9)


def test_per_link_delays_change_the_run_and_are_checked():
    extra = [[0.0, 0.0, 0.5, 0.0], [0.0] * 4, [0.0] * 4, [0.5, 0.0, 0.0, 0.0]]
    s = load_scenario("delay-unaware", {"delay.link_extra_s": extra})
    assert s.nominal_tau_s() == pytest.approx(0.7)
    run = simulate(s)[0]
    base = simulate(load_scenario("delay-unaware"))[0]
    assert np.abs(run.x - base.x).max() > 0.1  # the a = 0.3 coupling terms arrive later
    with pytest.raises(ValueError, match="link_extra_s"):
        load_scenario("paper", {"delay.link_extra_s": [[0.1, 0.1]]})
