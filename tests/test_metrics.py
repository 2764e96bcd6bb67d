import numpy as np
import pytest
from scipy.integrate import quad
from wingman.validation.loop import metrics
from wingman.validation.loop.parts import plant_parts
from wingman.validation.loop.plants import (
    IdealPlant,
    one_minus_cosine_double_integral,
    one_minus_cosine_integral_m,
    one_minus_cosine_mps,
)
from wingman.validation.loop.scenario import GustSpec, load_scenario
from wingman.validation.loop.simulate import simulate


def test_iae_itae_of_constant_and_linear_errors(make_run):
    t = np.linspace(0.0, 10.0, 101)
    sigma = np.zeros((101, 2, 6))
    sigma[:, 0, 0] = -3.0  # |sigma| = 3 for UAV1 on x
    sigma[:, 1, 0] = 2.0 * t  # 2 t for UAV2 on x
    sigma[:, 1, 1] = 4.0  # 4 for UAV2 on y
    run = make_run(t, sigma)
    iae = metrics.iae(run)
    itae = metrics.itae(run)
    assert iae["x"] == pytest.approx(3 * 10 + 10**2)  # int 3 + int 2t
    assert iae["y"] == pytest.approx(40.0)
    assert iae["z"] == 0.0
    assert itae["y"] == pytest.approx(4 * 10**2 / 2)
    # int_0^10 3 t + 2 t^2 dt = 150 + 666.67; trapezoid on 0.1 s has O(dt^2) error on t^2
    assert itae["x"] == pytest.approx(150 + 2000 / 3, rel=1e-3)


def test_iae_of_a_decaying_exponential(make_run):
    t = np.linspace(0.0, 30.0, 30001)
    sigma = np.zeros((t.size, 1, 6))
    sigma[:, 0, 2] = 100.0 * np.exp(-t / 2.0)
    run = make_run(t, sigma)
    assert metrics.iae(run)["z"] == pytest.approx(200.0 * (1 - np.exp(-15)), rel=1e-6)
    assert metrics.itae(run)["z"] == pytest.approx(400.0, rel=1e-4)  # int t a e^-t/T = a T^2


def test_max_and_absolute_error_series(make_run):
    t = np.array([0.0, 1.0])
    sigma = np.zeros((2, 3, 6))
    sigma[0, :, 0] = [1.0, -4.0, 2.0]
    sigma[1, :, 0] = [1.0, 2.0, 3.0]
    run = make_run(t, sigma)
    np.testing.assert_array_equal(metrics.max_error(run)[:, 0], [4.0, 3.0])
    # max - min over the five UAVs, leader (sigma = 0) included
    np.testing.assert_array_equal(metrics.absolute_error(run)[:, 0], [6.0, 3.0])


def test_settling_final_and_observer_times(make_run):
    t = np.arange(0.0, 10.01, 1.0)
    sigma = np.zeros((t.size, 2, 6))
    sigma[:, 0, 0] = [100, 50, 20, 5, 3, 1, 2, 1, 1, 1, 0.5]
    xhat_err = np.zeros((t.size, 2, 6))
    xhat_err[:, 1, 3] = [10, 5, 0.2, 0.05, 0.09, 0.01, 0, 0, 0, 0, 0]
    run = make_run(t, sigma, xhat_err)
    assert metrics.settling_time_s(run, 0.02) == 5.0  # band 2 m; last sample above is 3 m at t = 4
    assert metrics.final_error_m(run) == 0.5
    assert metrics.observer_convergence_s(run, 0.01) == 3.0  # band 0.1; last above is t = 2
    sigma[-1, 0, 0] = 10.0
    assert metrics.settling_time_s(make_run(t, sigma), 0.02) is None


def test_gust_formula_and_its_integral():
    g = GustSpec(amplitude_mps=15.0, start_s=5.0, duration_s=5.0)
    assert one_minus_cosine_mps(7.5, g) == pytest.approx(15.0)
    assert one_minus_cosine_mps(4.9, g) == 0.0 and one_minus_cosine_mps(10.1, g) == 0.0
    for t in (6.0, 8.3, 12.0):
        expect = quad(lambda s: float(one_minus_cosine_mps(s, g)), 0.0, t, points=[5, 10])[0]
        assert one_minus_cosine_integral_m(t, g) == pytest.approx(expect, rel=1e-9)
    assert one_minus_cosine_integral_m(20.0, g) == pytest.approx(15.0 * 5.0 / 2)


def test_double_integral_of_the_gust_is_the_closed_form():
    g = GustSpec(amplitude_mps=8.0, start_s=2.0, duration_s=5.0)
    t = np.linspace(0.0, 12.0, 24001)
    v = np.concatenate(
        [
            [0.0],
            np.cumsum(
                0.5
                * np.diff(t)
                * (one_minus_cosine_mps(t[1:], g) + one_minus_cosine_mps(t[:-1], g))
            ),
        ]
    )
    p = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(t) * (v[1:] + v[:-1]))])
    assert np.allclose(one_minus_cosine_double_integral(t, g), p, atol=1e-6)


@pytest.mark.parametrize("model", ["wind", "velocity_disturbance"])
def test_the_ideal_gust_models_on_an_uncontrolled_follower(model):
    # no feedback: each follower drifts by the gust's own response only
    s = load_scenario(
        "gust",
        {
            "controller.feedback_gains": [0.0] * 4,
            "controller.coupling_gain": 0.0,
            "gust.model": model,
            "simulation.horizon_s": 12.0,
            "criterion.cap_s": 12.0,
        },
    )
    run = simulate(s)[0]
    drift = run.sigma[:, 0, :3] - run.sigma[0, 0, :3]
    unit = GustSpec(amplitude_mps=1.0, start_s=5.0, duration_s=5.0)
    shape = (one_minus_cosine_integral_m if model == "wind" else one_minus_cosine_double_integral)(
        run.t_s, unit
    )
    assert np.allclose(drift, shape[:, None] * np.array([15.0, 10.0, 8.0]), atol=1e-9)


def test_a_gust_front_reaches_the_aircraft_in_the_order_of_their_along_wind_positions():
    # a headwind front (blowing west at 20 m/s) through a formation flying east at 50 m/s,
    # reaching the leader at 5 s: the easternmost aircraft first. Table 3: x = 200 (UAV0, UAV1),
    # 100 (UAV4), 0 (UAV2, UAV3)
    s = load_scenario(
        "paper",
        {
            "gust.amplitude_mps": 5.0,
            "gust.direction": [-1.0, 0.0, 0.0],
            "gust.front_speed_mps": 20.0,
            "gust.apply_to_leader": True,
        },
    )
    plant = IdealPlant(plant_parts(s))
    for _ in range(s.n_steps):
        plant.measure()
        plant.advance(np.zeros((1, 4, 3)))
    start = plant._front.start_s
    assert start[0] == pytest.approx(5.0) and start[1] == pytest.approx(5.0, abs=0.02)
    # 100 m and 200 m further west, closing at 70 m/s
    assert start[4] == pytest.approx(5.0 + 100 / 70, abs=0.02)
    assert start[2] == pytest.approx(5.0 + 200 / 70, abs=0.02) and start[3] == start[2]
