"""The communication model: the paper's network reproduced, loss statistics, timeouts, graphs."""

import numpy as np
import pytest
from wingman.controllers.laws import coupled_command
from wingman.controllers.network import LinkLoss, LossModel, Network, spanning_tree_over_dwells
from wingman.validation.loop.scenario import ScenarioError, load_scenario
from wingman.validation.loop.simulate import simulate


@pytest.mark.parametrize("name", ["paper", "small-signal", "delay-unaware", "five-agents"])
def test_the_network_path_with_the_papers_settings_is_bit_for_bit_today(name):
    # a timeout longer than the horizon forces the network model without changing anything
    a = simulate(load_scenario(name))[0]
    b = simulate(load_scenario(name, {"network.timeout_s": 600.0}))[0]
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u_mps2, b.u_mps2)


def test_bernoulli_loss_drops_its_share_of_ten_thousand_messages():
    loss = LinkLoss(LossModel("bernoulli", probability=0.3), [np.random.default_rng(4)], 10)
    lost = np.concatenate([loss.lost().ravel() for _ in range(100)])  # 10^4 messages
    assert lost.size == 10_000 and 0.27 <= lost.mean() <= 0.33


def test_gilbert_elliott_bursts_have_the_stated_mean_length():
    # lose every message in the bad state, none in the good: a burst is a bad spell, whose
    # length is geometric with mean 1 / P(bad -> good) = 4 messages
    model = LossModel("gilbert_elliott", good_to_bad=0.05, bad_to_good=0.25)
    loss = LinkLoss(model, [np.random.default_rng(5)], 1)
    seq = np.array([loss.lost()[0, 0, 0] for _ in range(40_000)])
    edges = np.diff(np.concatenate([[0], seq.astype(int), [0]]))
    lengths = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    assert lengths.size > 500 and lengths.mean() == pytest.approx(4.0, rel=0.1)
    assert seq.mean() == pytest.approx(0.05 / 0.30, rel=0.1)  # stationary P(bad)


def network(n=3, loss=None, timeout=0, every=1, jitter=0, steps=50, base=2, seed=0):
    loss = loss or LossModel()
    return Network(
        np.full((steps, 1), base),
        np.zeros((n, n), dtype=np.int64),
        every,
        jitter,
        loss,
        timeout,
        [(0, ~np.eye(n, dtype=bool))],
        None,
        [np.random.default_rng(seed)],
    )


def test_messages_arrive_late_and_a_silent_neighbour_times_out():
    net = network(loss=LossModel("bernoulli", probability=1.0), timeout=5)
    for k in range(20):
        ages, heard = net.step(k)
        own = np.diag(heard[0])
        assert own.all() == (k >= 2)  # own error, as late as the delay, never lost
        assert not (heard[0] & ~np.eye(3, dtype=bool)).any()  # every other message lost
    quiet = network(timeout=5)
    ages, heard = quiet.step(0)
    assert not heard.any()
    for k in range(1, 10):
        ages, heard = quiet.step(k)
    assert heard.all() and (ages == 2).all()


def test_a_newer_message_is_never_replaced_by_an_older_one():
    # jitter up to 5 steps reorders arrivals; what a receiver holds only ever gets newer
    net = network(jitter=5, steps=200, seed=3)
    newest = np.full((1, 3, 3), -1)
    for k in range(200):
        ages, heard = net.step(k)
        held = np.where(heard, k - ages, -1)
        assert (held >= newest).all()
        newest = held
        assert (ages[heard] <= 2 + 5).all()


def test_a_timed_out_neighbour_leaves_the_law():
    # receiver 0 hears 1 (lost) and 2; with 1 dropped its law is K_0 rho_0 + a (rho_0 - rho_2)
    pi = np.array([[5.0 + 0.6, -0.3, -0.3], [0.0, 5.0, 0.0], [0.0, 0.0, 5.0]])
    rng = np.random.default_rng(0)
    rho = rng.normal(size=(1, 3, 3, 6))
    available = np.ones((1, 3, 3), dtype=bool)
    available[0, 0, 1] = False
    u = coupled_command(pi, 0.02, 0.1, rho, available)
    f = 0.02 * rho[0, 0, :, :3] + 0.1 * rho[0, 0, :, 3:]
    expected = -(5.0 * f[0] + 0.3 * (f[0] - f[2]))
    assert np.allclose(u[0, 0], expected)


def test_a_schedule_that_loses_its_spanning_tree_is_reported():
    s = load_scenario("switching")
    dwells = spanning_tree_over_dwells(
        [(t, topo.adjacency, topo.pinning) for t, topo in s.graphs()], s.simulation.horizon_s
    )
    assert [d["spanning_tree"] for d in dwells] == [True, False, True]
    assert dwells[1]["unreachable"] and dwells[1]["start_s"] == 20.0


def test_bad_network_values_are_refused():
    for key, value in [
        ("network.loss_probability", 1.5),
        ("network.broadcast_period_s", 0.01),
        ("network.link_failure", [0.1]),
        ("network.loss", "sometimes"),
    ]:
        with pytest.raises(ScenarioError, match="network"):
            load_scenario("paper", {key: value})


def test_same_seed_same_losses():
    s = load_scenario("lossy")
    a, b = simulate(s)[0], simulate(s)[0]
    assert np.array_equal(a.x, b.x) and a.extras["messages_lost"] > 0
    c = simulate(load_scenario("lossy", {"simulation.seed": 1}))[0]
    assert not np.array_equal(a.x, c.x)


RING = {
    "formation.shape": "vee",
    "formation.count": 4,
    "topology.graph": "ring",
    "controller.gain": 5.5,
    "controller.coupling_form": "minus_laplacian",
    "criterion.tolerance_m": 1e-9,
    "criterion.window_s": 30.0,
}


@pytest.mark.parametrize(
    "coupling, key, value",
    [
        (2.0, "extra", 1.0),
        (4.0, "extra", 1.0),
        (2.0, "network.broadcast_period_s", 1.0),
        (4.0, "network.broadcast_period_s", 1.0),
    ],
)
def test_the_exact_network_stability_predicts_the_simulated_growth(coupling, key, value):
    # a ring whose own gains the coupling lowers (Pi = Theta - a L): stable at a = 2, unstable
    # at a = 4, with every link 1 s late, or every message broadcast once a second
    from wingman.validation.studies.certify import closed_loop, network_stability

    ov = {**RING, "controller.coupling_gain": coupling}
    if key == "extra":
        extra = np.full((4, 4), value)
        np.fill_diagonal(extra, 0.0)
        ov["delay.link_extra_s"] = extra.tolist()
    else:
        ov[key] = value
    stable = coupling == 2.0
    end = 300.0 if stable else 60.0  # a growth of 0.4 1/s overflows in a few minutes
    ov.update({"simulation.horizon_s": end, "criterion.cap_s": end})
    s = load_scenario("small-signal", ov)
    predicted = network_stability(s, closed_loop(s))
    run = simulate(s)[0]
    # the envelope's slope over the last two thirds (several modes beat: a long fit)
    err = np.linalg.norm(run.sigma[..., :3], axis=-1).max(axis=1)
    late = run.t_s >= end / 3
    measured = np.polyfit(run.t_s[late], np.log(err[late]), 1)[0]
    assert predicted["stable"] == stable == (measured < 0)
    assert measured == pytest.approx(predicted["growth_rate_per_s"], rel=0.15)


def test_delayed_observer_messages_arrive_exactly_tau_late():
    from wingman.validation.loop.parts import build
    from wingman.validation.loop.simulate import _Comms

    s = load_scenario("paper", {"network.observer_messages": "delayed"})
    comms = _Comms(build([s], [s.simulation.seed]).exchange)
    n, steps = s.n_followers, round(s.delay.tau_s * s.simulation.rate_hz)
    rng = np.random.default_rng(0)
    sent = []
    for k in range(3 * steps):
        x, xhat, rho = (rng.normal(size=(1, n, 6)) for _ in range(3))
        x0 = rng.normal(size=(1, 6))
        comms.exchange(k, x, xhat, rho, x0)
        sent.append((xhat[0], x0[0]))
        neighbours, heard, (leader, leader_ok) = comms._held
        if k < steps:
            continue
        xhat_then, x0_then = sent[k - steps]
        links = s.build_topology().follower_adjacency > 0
        assert heard[0][links].all() and leader_ok.all()
        for i, j in zip(*np.nonzero(heard[0]), strict=True):  # j's estimate of tau ago, at i
            assert np.array_equal(neighbours[0, i, j], xhat_then[j])
        assert np.array_equal(leader.reshape(-1), x0_then)
