import dataclasses

import numpy as np
import pytest
from wingman.aircraft.config import AuthoritySpec
from wingman.controllers.response import (
    decay_rate_per_s,
    disturbance_response,
    one_minus_cosine_rate_mps2,
)
from wingman.controllers.stability import ClosedLoop, spectral_abscissa
from wingman.validation.loop.plants import LimitedIdealPlant, one_minus_cosine_mps
from wingman.validation.loop.scenario import GustSpec, load_scenario
from wingman.validation.loop.simulate import simulate
from wingman.validation.studies.certify import closed_loop, simulated_growth_rate

PAPER_GUST = [15.0, 10.0, 8.0]  # Sec. 5.3: d_v = (1/2) [15, 10, 8] (1 - cos(...)), m/s


def _formed_up_gust_scenario():
    """small-signal started formed up (leader + offsets), with the paper's gust on the followers."""
    base = load_scenario("small-signal")
    formed = np.array(base.leader.position_m) + np.array(base.formation.offsets_m)
    overrides = {
        "formation.initial_position_m": formed.tolist(),
        "gust.amplitude_mps": float(np.linalg.norm(PAPER_GUST)),
        "gust.direction": PAPER_GUST,
    }
    if "model" in {f.name for f in dataclasses.fields(GustSpec)}:
        overrides["gust.model"] = "wind"  # a wind that carries the vehicle: a_d = w'(t)
    return load_scenario("small-signal", overrides)


def _gust_input(scenario, rate_hz):
    g = scenario.gust
    t = np.arange(round(scenario.simulation.horizon_s * rate_hz) + 1) / rate_hz
    direction = np.array(g.direction) / np.linalg.norm(g.direction)
    w_dot = one_minus_cosine_rate_mps2(t, g.amplitude_mps, g.start_s, g.duration_s)
    return t, w_dot[:, None] * direction


def _peak_error(run):
    return np.linalg.norm(run.sigma[..., :3], axis=-1).max(axis=1)


def test_one_minus_cosine_rate_is_the_derivative_of_the_plants_gust():
    g = _formed_up_gust_scenario().gust
    t = np.linspace(0, 15, 30_001)
    numeric = np.gradient(one_minus_cosine_mps(t, g), t)
    analytic = one_minus_cosine_rate_mps2(t, g.amplitude_mps, g.start_s, g.duration_s)
    assert np.max(np.abs(numeric - analytic)) < 1e-3 * np.max(np.abs(analytic))


def test_gust_response_matches_the_simulated_loop():
    scenario = _formed_up_gust_scenario()
    run = simulate(scenario)[0]
    simulated = _peak_error(run)
    assert simulated[0] < 1e-9  # formed up: the gust is the only excitation
    loop = closed_loop(scenario)
    t, accel = _gust_input(scenario, 240)
    pred = disturbance_response(loop, scenario.nominal_tau_s(), t, accel)
    # measured: predicted 23.727 m vs simulated 23.797 m (-0.29 %), the 60 Hz hold's effect
    assert pred.peak_position_error_m == pytest.approx(simulated.max(), rel=0.01)
    assert pred.peak_time_s == pytest.approx(run.t_s[simulated.argmax()], abs=0.1)
    on_grid = np.interp(run.t_s, t, pred.position_error_m)
    assert np.sqrt(np.mean((on_grid - simulated) ** 2)) < 0.005 * simulated.max()
    # the zero-order hold acts as half a sample of extra delay: with it the match is exact
    held = disturbance_response(loop, scenario.nominal_tau_s() + 0.5 * scenario.dt_s, t, accel)
    assert held.peak_position_error_m == pytest.approx(simulated.max(), rel=1e-4)
    # per follower and state, position and velocity
    pred_sigma = np.stack(
        [np.interp(run.t_s, t, held.sigma[:, i, j]) for i in range(4) for j in range(6)], axis=1
    )
    scale = np.abs(run.sigma).max(axis=0).reshape(-1)
    assert np.max(np.abs(pred_sigma - run.sigma.reshape(len(run.t_s), -1)) / scale) < 2e-3


def test_gust_response_with_lag_matches_the_lagged_plant():
    lag = 0.883  # aircraft/J3Cub.toml [gains] lag_s
    scenario = _formed_up_gust_scenario()
    big = AuthoritySpec(1e6, -1e6, 1e6, 1e6, 1e6)  # no clipping: the lag rung alone
    run = simulate(scenario, lambda p: LimitedIdealPlant(p, big, lag))[0]
    simulated = _peak_error(run)
    base = closed_loop(scenario)
    loop = ClosedLoop(base.pi, base.position_gain, base.velocity_gain, lag)
    t, accel = _gust_input(scenario, 240)
    pred = disturbance_response(loop, scenario.nominal_tau_s() + 0.5 * scenario.dt_s, t, accel)
    assert pred.peak_position_error_m == pytest.approx(simulated.max(), rel=2e-3)
    # the lag lets the gust push the formation further than the double integrator does
    plain = disturbance_response(base, scenario.nominal_tau_s(), t, accel)
    assert pred.peak_position_error_m > 1.2 * plain.peak_position_error_m


@pytest.mark.parametrize("lag", [0.0, 0.9])
@pytest.mark.parametrize("entry", ["acceleration", "command"])
def test_step_disturbance_settles_at_the_final_value(lag, entry):
    # final value theorem: Sigma_p(0) = (f_p Pi)^{-1} a for a step of a, with either entry
    loop = ClosedLoop(closed_loop(load_scenario("paper")).pi, 0.02, 0.1, lag)
    t = np.arange(0, 400, 0.05)
    a = np.array([0.3, -0.2, 0.1])
    accel = np.where(t[:, None] >= 5.0, a, 0.0)
    res = disturbance_response(loop, 0.2, t, accel, entry=entry)
    final = np.linalg.solve(0.02 * loop.pi, np.ones(4))[:, None] * a
    settled = np.searchsorted(t, 300.0)  # long after the step, before the input's end
    np.testing.assert_allclose(res.sigma[settled, :, :3], final, rtol=1e-6)
    np.testing.assert_allclose(res.sigma[settled, :, 3:], 0.0, atol=1e-6 * np.abs(final).max())
    # the velocity error is the derivative of the position error
    dv = np.gradient(res.sigma[:, 0, 0], t)
    inside = (t > 6) & (t < 390)
    assert np.max(np.abs(dv - res.sigma[:, 0, 3])[inside]) < 1e-3 * np.abs(dv).max()


def test_decay_rate_is_the_spectral_abscissa_and_matches_simulation():
    scenario = load_scenario("small-signal")
    loop = closed_loop(scenario)
    tau = 1.0
    rate = decay_rate_per_s(loop, tau)
    assert rate == spectral_abscissa(loop, tau)
    simulated = simulated_growth_rate(scenario, tau, 60.0)  # above the rounding floor
    assert simulated == pytest.approx(rate, abs=0.01)
    # with the lag: the lagged plant decays at the lag-augmented rightmost root
    lag = 1.017
    lagged = ClosedLoop(loop.pi, loop.position_gain, loop.velocity_gain, lag)
    big = AuthoritySpec(1e6, -1e6, 1e6, 1e6, 1e6)
    s = dataclasses.replace(
        scenario,
        delay=dataclasses.replace(scenario.delay, tau_s=tau),
        simulation=dataclasses.replace(scenario.simulation, horizon_s=60.0),
    )
    run = simulate(s, lambda p: LimitedIdealPlant(p, big, lag))[0]
    err = np.linalg.norm(run.sigma.reshape(len(run.t_s), -1), axis=1)
    w, mid = len(err) // 6, len(err) // 2
    dt = run.t_s[-w:].mean() - run.t_s[mid - w : mid].mean()
    lag_rate = np.log(err[-w:].max() / err[mid - w : mid].max()) / dt
    assert lag_rate == pytest.approx(decay_rate_per_s(lagged, tau), abs=0.01)
    assert decay_rate_per_s(lagged, tau) > rate  # the lag slows the decay at this delay


def test_disturbance_response_refuses_bad_input():
    loop = closed_loop(load_scenario("paper"))
    t = np.arange(0, 10, 0.1)
    with pytest.raises(ValueError, match="uniform"):
        disturbance_response(loop, 0.2, t**2, np.zeros((len(t), 3)))
    with pytest.raises(ValueError, match="accel_mps2"):
        disturbance_response(loop, 0.2, t, np.zeros((len(t), 2)))
    with pytest.raises(ValueError, match="not stable"):
        disturbance_response(loop, 2.0, t, np.zeros((len(t), 3)))
