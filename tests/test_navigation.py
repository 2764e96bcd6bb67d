"""Navigation errors (GNSS-like bias and noise on each follower's own state)."""

import numpy as np
import pytest
from wingman.validation.cli import main
from wingman.validation.loop.navigation import NavigationErrors
from wingman.validation.loop.scenario import NavigationSpec, load_scenario
from wingman.validation.loop.simulate import simulate


def test_a_bias_moves_the_equilibrium_to_minus_the_bias_and_the_velocity_bias_ratio():
    # Eq. 11 at rest: Pi (f_p (rho_p + b_p) + f_v b_v) = 0 with rho_v = 0, Pi non-singular, so
    # rho_p = -b_p - (f_v / f_p) b_v for every follower, whatever the graph and the gains
    over = {
        "navigation.position_bias_m": [2.0, 1.0, 3.0],
        "navigation.velocity_bias_mps": [0.2, 0.1, 0.0],
        "simulation.horizon_s": 120.0,
    }
    s = load_scenario("paper", over)
    run = simulate(s)[0]
    nav = NavigationErrors(s.navigation, s.n_followers, s.dt_s, [s.simulation.seed])
    c = s.controller
    expected = -nav.bias[0, :, :3] - c.velocity_gain / c.position_gain * nav.bias[0, :, 3:]
    assert np.abs(nav.bias[0]).max() > 0.5  # the draw is not trivially small
    assert run.sigma[-1, :, :3] == pytest.approx(expected, abs=1e-4)
    assert run.sigma[-1, :, 3:] == pytest.approx(0.0, abs=1e-5)


def test_noise_has_its_stated_sigma_and_correlation_and_the_same_seed_repeats():
    spec = NavigationSpec(position_noise_m=(1.0, 2.0, 0.5), correlation_s=2.0)
    draws = []
    for _ in range(2):
        nav = NavigationErrors(spec, 3, 0.1, [7])
        draws.append(np.array([nav(np.zeros((1, 3, 6)))[0] for _ in range(20000)]))
    assert np.array_equal(draws[0], draws[1])
    noise = draws[0] - nav.bias[0]
    assert noise[..., :3].std(axis=(0, 1)) == pytest.approx([1.0, 2.0, 0.5], rel=0.1)
    assert np.abs(noise[..., 3:]).max() == 0.0
    lag = 20  # 2 s at 10 Hz: autocorrelation exp(-1)
    a = noise[:-lag, :, 0].ravel()
    b = noise[lag:, :, 0].ravel()
    assert np.corrcoef(a, b)[0, 1] == pytest.approx(np.exp(-1.0), abs=0.05)


def test_the_metrics_use_the_true_state_and_exact_navigation_changes_nothing():
    paper = simulate(load_scenario("paper"))[0]
    zero = simulate(load_scenario("paper", {"navigation.correlation_s": 5.0}))[0]
    assert np.array_equal(paper.sigma, zero.sigma)  # all sigmas zero: the paper's loop, bit for bit
    noisy = simulate(load_scenario("gnss"))[0]
    assert np.abs(noisy.sigma[-1, :, :3]).max() > 0.5  # the true formation carries the errors


@pytest.mark.parametrize(
    "key, value, needle",
    [
        ("navigation.position_noise_m", "[1.0, 1.0]", "needs 3 values"),
        ("navigation.position_bias_m", "[1.0, -1.0, 1.0]", "position_bias_m (n) must be in"),
        ("navigation.velocity_noise_mps", "[0.0, 0.0, 1e3]", "velocity_noise_mps (u) must be in"),
        ("navigation.correlation_s", "-1.0", "correlation_s must be in"),
    ],
)
def test_bad_navigation_values_are_exit_2(capsys, key, value, needle):
    assert main(["ideal", "gnss", "--set", f"{key}={value}"]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1, err
