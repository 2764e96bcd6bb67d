import numpy as np
import pytest
from scipy.linalg import expm
from wingman.controllers.model import (
    leader_state,
    state_matrices,
    step_double_integrator,
)
from wingman.validation.loop.metrics import position_error_norm
from wingman.validation.loop.scenario import load_scenario
from wingman.validation.loop.simulate import simulate


def test_step_matches_constant_acceleration_closed_form():
    x = np.array([1.0, -2.0, 3.0, 4.0, 0.5, -1.0])
    u = np.array([0.3, -0.2, 0.1])
    dt, n = 0.01, 250
    for _ in range(n):
        x = step_double_integrator(x, u, dt)
    t = n * dt
    p = np.array([1.0, -2.0, 3.0]) + np.array([4.0, 0.5, -1.0]) * t + 0.5 * u * t**2
    np.testing.assert_allclose(x[:3], p, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(x[3:], np.array([4.0, 0.5, -1.0]) + u * t, atol=1e-12)


def test_step_matches_matrix_exponential_of_eq1():
    a, b = state_matrices()
    dt = 0.37
    aug = np.zeros((9, 9))
    aug[:6, :6], aug[:6, 6:] = a, b
    phi = expm(aug * dt)
    x = np.arange(6.0)
    u = np.array([1.0, 2.0, -3.0])
    np.testing.assert_allclose(step_double_integrator(x, u, dt), phi[:6, :6] @ x + phi[:6, 6:] @ u)


def test_leader_is_constant_velocity():
    x0 = np.array([200.0, 200.0, 3000.0, 50.0, -3.0, 1.0])
    s = leader_state(x0, np.array([0.0, 2.0]))
    np.testing.assert_allclose(s[1], [300.0, 194.0, 3002.0, 50.0, -3.0, 1.0])


def _single_follower(rate_hz: int):
    overrides = {
        "formation.offsets_m": [[-50.0, 0.0, 0.0]],
        "formation.initial_position_m": [[130.0, 160.0, 3020.0]],
        "topology.adjacency": [[0, 0], [0, 0]],
        "topology.pinning": [1],
        "controller.feedback_gains": [5.0],
        "controller.coupling_gain": 0.0,
        "delay.kind": "none",
        "simulation.rate_hz": rate_hz,
        "simulation.horizon_s": 30.0,
    }
    return load_scenario("paper", overrides)


@pytest.mark.parametrize("rate_hz", [60, 600])
def test_single_follower_delay_free_response_is_the_closed_form(rate_hz):
    s = _single_follower(rate_hz)
    run = simulate(s)[0]
    # Closed loop of one axis: sigma'' = -K (f_v sigma' + f_p sigma).
    k, fp, fv = 5.0, 0.02, 0.1
    acl = np.array([[0.0, 1.0], [-k * fp, -k * fv]])
    s0 = run.sigma[0, 0]
    expect = np.stack(
        [
            np.stack([expm(acl * t) @ np.array([s0[a], s0[a + 3]]) for a in range(3)])
            for t in run.t_s
        ]
    )
    got = np.stack([run.sigma[:, 0, :3], run.sigma[:, 0, 3:]], axis=-1)
    err = np.abs(got - expect).max()
    # Zero-order hold on a 0.5 rad/s loop: error of order dt * |sigma0| * omega.
    assert err < 0.6 * abs(s0[:3]).max() / rate_hz, err


def test_single_follower_error_shrinks_with_the_step():
    errs = []
    for rate in (30, 300):
        run = simulate(_single_follower(rate))[0]
        errs.append(position_error_norm(run)[run.t_s.searchsorted(5.0)].item())
    # The sampled loop converges to the continuous one: the 5 s error changes by < 1 %.
    assert abs(errs[0] - errs[1]) < 0.01 * errs[1]
