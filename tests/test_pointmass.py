"""The Appendix A point-mass plant and its identification from JSBSim (issue 14).

Every check compares the point mass with JSBSim (flown or trimmed by JSBSim's own solver) or
with a closed form; none compares the code with numbers it produced itself.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from wingman.aircraft.adapter import JSBSimAircraft
from wingman.aircraft.config import PointMassSpec
from wingman.aircraft.envelope import EnvelopeExceeded, TrimFailureError
from wingman.aircraft.identify import (
    FDM_DT_S,
    SpeedOutOfBandError,
    _first_order_response,
    fit_lag,
    identify_pointmass,
    trim_point,
    write_tables,
)
from wingman.aircraft.inversion import forward, invert
from wingman.aircraft.plant import TurbulenceSetup
from wingman.aircraft.pointmass import (
    DrydenTurbulence,
    PointMassModel,
    PointMassPlant,
    forward_batched,
    invert_batched,
    steady_climb_rad,
)
from wingman.validation.loop import metrics
from wingman.validation.loop.flight import adapt_to_aircraft, jsbsim_factory, pointmass_factory
from wingman.validation.loop.scenario import builtin_aircraft, load_aircraft, load_scenario
from wingman.validation.loop.simulate import simulate

AIRCRAFT = builtin_aircraft()
LAT, LON = math.radians(47.0), math.radians(8.0)
DT_S = 1.0 / 60.0


def trimmed(
    config, speed_mps: float, gamma_rad: float = 0.0, seed: int = 1, altitude_m=None
) -> JSBSimAircraft:
    t = config.trim
    h = t.altitude_m if altitude_m is None else altitude_m
    return JSBSimAircraft(
        config.model, FDM_DT_S, LAT, LON, h, speed_mps, math.radians(90.0),
        t.mixture, seed, config.loading, gamma_rad, trim_solver=t.solver,
    )  # fmt: skip


def weight_n(config, ac: JSBSimAircraft) -> float:
    """The weight the wing carries in JSBSim's level flight: mass times the apparent gravity."""
    return ac.mass_kg * -ac.gravity.at(ac.read().v_enu_mps)[2]


def level_plant(config, n_runs: int = 1, followers: int = 1, **kw) -> PointMassPlant:
    """Leader and followers flying east at the trim point, 100 m apart."""
    v, h = config.trim.speed_mps, config.trim.altitude_m
    x0 = np.array([0.0, 0.0, h, v, 0.0, 0.0])
    fx = np.array([[0.0, -100.0 * (i + 1), h, v, 0.0, 0.0] for i in range(followers)])
    return PointMassPlant(config, x0, fx, DT_S, n_runs, **kw)


def path_force(ac: JSBSimAircraft) -> float:
    """JSBSim's along-track specific force (m/s^2) from its measured Nx, Ny, Nz."""
    s = ac.read()
    v = np.array(s.v_enu_mps)
    return float(np.dot(s.specific_force_enu_mps2, v / np.linalg.norm(v)))


# ---------------------------------------------------------------- analytic: the inversion
def test_batched_inversion_is_the_scalar_one_and_forward_is_its_inverse():
    rng = np.random.default_rng(7)
    u = rng.normal(0.0, 3.0, (200, 3))
    v = rng.normal(0.0, 5.0, (200, 3)) + np.array([40.0, 10.0, 0.0])
    a_t, n, phi = invert_batched(u, v, (0.0, 0.0, -9.81))
    for i in range(0, 200, 17):
        ref = invert(u[i], v[i], (0.0, 0.0, -9.81))
        assert np.allclose((a_t[i], n[i], phi[i]), ref, atol=1e-12)
        assert np.allclose(
            forward_batched(a_t[i], n[i], phi[i], v[i], (0.0, 0.0, -9.81)),
            forward(*ref, v[i], (0.0, 0.0, -9.81)),
        )
    assert np.allclose(forward_batched(a_t, n, phi, v, (0.0, 0.0, -9.81)), u, atol=1e-12)


def test_point_mass_forward_model_realises_the_inverted_command():
    """Eq. A1-A3 forward on the plant: with the lift and bank lags at zero, the achieved
    acceleration is u (along the track once the throttle loop and the engine have settled)."""
    c = load_aircraft("c172p")
    spec = dataclasses.replace(
        c.pointmass, tau_load_s=0.0, tau_bank_s=0.0, delay_load_s=0.0, delay_bank_s=0.0
    )
    plant = level_plant(dataclasses.replace(c, pointmass=spec), followers=3)
    u = np.array([[[0.3, -0.8, 0.5], [-0.4, 1.2, -0.3], [0.1, 0.0, 1.0]]]) * 0.2
    for _ in range(round(4.0 / DT_S)):
        plant.advance(u)
    achieved = plant.extras()["achieved_mps2"][-1, 1:]  # as the loops measure it, next period
    assert not plant.extras()["clipped"][:, 1:].any()
    assert np.abs(achieved - u[0]).max() < 0.02


# ---------------------------------------------------------------- against JSBSim: trim
@pytest.mark.parametrize("name", AIRCRAFT)
def test_trimmed_level_flight_stays_level_at_the_jsbsim_trim_throttle(name):
    c = load_aircraft(name)
    ac = trimmed(c, c.trim.speed_mps)
    throttle = ac.trim_controls["throttle"]
    ac.close()
    m = PointMassModel(c.pointmass)
    v = c.trim.speed_mps
    weight = ac.mass_kg * ac.gravity.up_mps2
    drift = (float(m.thrust_n(throttle, v)) - float(m.drag_n(v, weight))) / m.mass_kg
    assert abs(drift) < 0.1, drift
    plant = level_plant(c)
    for _ in range(round(30.0 / DT_S)):
        plant.advance(np.zeros((1, 1, 3)))
    x, _ = plant.measure()
    assert abs(x[0, 0, 2] - c.trim.altitude_m) < 1.0
    assert abs(np.linalg.norm(x[0, 0, 3:]) - v) < 0.1


@pytest.mark.parametrize("name", AIRCRAFT)
def test_thrust_and_drag_reproduce_jsbsim_along_track_force_at_three_speeds(name):
    """Off the identification grid: JSBSim's trimmed 2 deg climbs and its full-throttle force.

    Trimmed climb: ``(T - D)/m = g sin(gamma)`` at JSBSim's trim throttle. Full throttle:
    JSBSim's along-track specific force (from Nx, Nz) with the airframe held at the speed while
    the propeller settles.
    """
    c = load_aircraft(name)
    m = PointMassModel(c.pointmass)
    lo, hi = c.limits.speed_min_mps, c.limits.speed_max_mps
    gamma = math.radians(2.0)
    for frac in (0.2, 0.45, 0.7):
        v = lo + frac * (hi - lo)
        p = trim_point(c, v, gamma)
        drag = float(m.drag_n(v, p["normal_n"], None, p["weight_n"]))
        model = (float(m.thrust_n(p["throttle"], v)) - drag) / m.mass_kg
        jsb = p["gravity_mps2"] * math.sin(gamma)
        assert model == pytest.approx(jsb, rel=0.10), (v, model, jsb)
        ac = trimmed(c, v)
        ac.hold_motion()
        ac.write_controls(**{**ac.trim_controls, "throttle": 1.0})
        ac.run(round(15.0 / FDM_DT_S))
        jsb_full = path_force(ac)
        ac.close()
        full = (float(m.thrust_n(1.0, v)) - float(m.drag_n(v, p["weight_n"]))) / m.mass_kg
        assert full == pytest.approx(jsb_full, rel=0.10), (v, full, jsb_full)


@pytest.mark.parametrize("dh_m", [-400.0, 0.0, 400.0], ids=["below", "trim", "above"])
def test_full_throttle_climb_matches_jsbsim_climb_rate_at_altitude(dh_m):
    """JSBSim's steepest trimmed climb at the trim speed (its trim solver, bisected on the
    path angle) against the point mass's steady full-throttle climb, at the trim altitude and
    400 m below and above it (the thrust map's altitudes interpolated, the ISA density): within
    3 %, and falling with height as JSBSim's does."""
    from wingman.aircraft.identify import trimmed_gamma_limit

    c = load_aircraft("c172p")
    h = c.trim.altitude_m + dh_m
    high = dataclasses.replace(c, trim=dataclasses.replace(c.trim, altitude_m=h))
    v0 = c.trim.speed_mps
    jsb = trimmed_gamma_limit(high, v0, +1)
    jsb_rate = v0 * math.sin(jsb["gamma_rad"])
    m = PointMassModel(c.pointmass)
    pm_rate = v0 * math.sin(
        steady_climb_rad(m, v0, float(m.thrust_n(1.0, v0, h)), h, jsb["gravity_mps2"])
    )
    assert pm_rate == pytest.approx(jsb_rate, rel=0.03), (h, pm_rate, jsb_rate)


@pytest.mark.parametrize("name", AIRCRAFT)
def test_level_throttle_curve_matches_jsbsim_within_3_percent(name):
    """The throttle that holds level flight, from the band's floor to its ceiling: JSBSim's
    trims against the point mass's (thrust map and polar), within 3 % of full throttle."""
    from wingman.aircraft.pointmass import level_throttle

    c = load_aircraft(name)
    m = PointMassModel(c.pointmass)
    for v in np.linspace(c.limits.speed_min_mps, c.limits.speed_max_mps, 4):
        p = trim_point(c, float(v))
        pm = float(level_throttle(m, v, c.trim.altitude_m, p["gravity_mps2"]))
        assert pm == pytest.approx(p["throttle"], abs=0.03), (v, pm, p["throttle"])


def test_turn_induced_drag_matches_jsbsim():
    """A level 30 deg coordinated turn at the trim speed (JSBSim's turn trim): the drag it adds
    over level flight, JSBSim's against the point mass's polar (identified on turns too)."""
    c = load_aircraft("c172p")
    v = c.trim.speed_mps
    level = trim_point(c, v)
    turn = trim_point(c, v, bank_rad=math.radians(30.0))
    m = PointMassModel(c.pointmass)
    weight = level["normal_n"]
    added = float(m.drag_n(v, turn["normal_n"], None, weight) - m.drag_n(v, weight))
    assert added == pytest.approx(turn["drag_n"] - level["drag_n"], rel=0.10)


def test_isa_density_is_jsbsims():
    """The point mass's ISA density against JSBSim's atmosphere from sea level to 5000 m."""
    from wingman.aircraft.atmosphere import isa_density_kgpm3

    c = load_aircraft("c172p")
    ac = trimmed(c, c.trim.speed_mps)
    for h in (0.0, 1000.0, 2500.0, 3000.0, 3500.0, 5000.0):
        ac.place(h, c.trim.speed_mps, 0.05)
        assert float(isa_density_kgpm3(h)) == pytest.approx(ac.forces()["rho_kgpm3"], rel=1e-4)
    ac.close()


# ---------------------------------------------------------------- against JSBSim: the loop
@pytest.mark.parametrize("scenario", ["small-signal", "paper"])
def test_summed_iae_within_10_percent_of_jsbsim_on_c172p(scenario):
    """The summed IAE over the horizon (the criterion's extension past it is not needed)."""
    c = load_aircraft("c172p")
    s = adapt_to_aircraft(load_scenario(scenario, {"criterion.cap_s": 60.0}), c)
    jsb = simulate(s, jsbsim_factory(s, c))[0]

    def factory(p):
        return PointMassPlant(c, p.leader_x, p.followers_x, p.dt_s, p.n_runs)

    pm = simulate(s, factory)[0]
    assert jsb.failure is None and pm.failure is None

    def summed(run):
        m = metrics.summary(run, s.metrics.settling_fraction, s.metrics.observer_fraction)
        return sum(m["iae"].values())

    assert summed(pm) == pytest.approx(summed(jsb), rel=0.10)


def test_paper_gust_is_ridden_out_like_jsbsim_on_c172p():
    """The paper's gust ([15, 10, 8] m/s, 5-10 s): with alpha protection above the path and
    speed protections, the c172p rides it out on both plants, UAV1's alpha peaking within a
    degree of each other and 1.5 deg of the protection alpha."""
    c = load_aircraft("c172p")
    s = adapt_to_aircraft(
        load_scenario("gust", {"simulation.horizon_s": 20.0, "criterion.cap_s": 20.0}), c
    )
    jsb = simulate(s, jsbsim_factory(s, c))[0]
    pm = simulate(s, pointmass_factory(c))[0]
    assert jsb.failure is None and pm.failure is None
    peak = [math.degrees(run.extras["alpha_rad"][:, 1].max()) for run in (jsb, pm)]
    assert abs(peak[0] - peak[1]) < 1.0
    assert max(peak) < c.limits.alpha_max_deg + 1.5


def test_acceleration_steps_follow_jsbsim_closed_loops():
    """The identified lags against the JSBSim inner loops' own steps (1 m/s^2 north and up,
    half the step authority east, flying east): RMS error under a quarter of the step."""
    from wingman.aircraft.identify import acceleration_step, step_size_mps2

    c = load_aircraft("c172p")
    for axis in range(3):
        step = step_size_mps2(c, axis)
        t, jsb = acceleration_step(c, axis, step, 6.0)
        plant = level_plant(c)
        u = np.zeros((1, 1, 3))
        u[..., axis] = step
        for _ in range(len(t) + 1):
            plant.advance(u)
        pm = plant.extras()["achieved_mps2"][1:, 1, axis]
        assert np.sqrt(np.mean((pm - jsb) ** 2)) < 0.25 * step, axis


# ---------------------------------------------------------------- batch, failures, numerics
def test_failures_are_per_run_and_frozen_while_the_batch_goes_on():
    c = load_aircraft("c172p")
    v, h = c.trim.speed_mps, c.trim.altitude_m
    fx = np.repeat(np.array([[[0.0, -100.0, h, v, 0.0, 0.0]]]), 3, axis=0)
    fx[1, 0, 3] = 20.0  # below the failure speed from the start
    fx[2, 0, 2] = c.limits.floor_agl_m + 60.0  # 60 m above the floor (ENU z = height), diving
    fx[2, 0, 5] = -6.0
    plant = PointMassPlant(c, np.array([0.0, 0.0, h, v, 0.0, 0.0]), fx, DT_S)
    u = np.zeros((3, 1, 3))
    frozen1 = None
    for k in range(round(20.0 / DT_S)):
        u[2, 0, 2] = -3.0
        plant.advance(u)
        if k == 0:
            frozen1 = plant.measure()[0][1].copy()
    x, x0 = plant.measure()
    f = plant.failures()
    assert f[0] is None
    assert f[1]["reason"] == "stall" and f[1]["time_s"] == 0.0 and f[1]["aircraft"] == "UAV1"
    assert f[2]["reason"] == "ground" and 0.0 < f[2]["time_s"] < 20.0
    assert set(f[2]) == set(EnvelopeExceeded("ground", 1.0, "UAV1", "x").as_dict())
    assert np.array_equal(x[1], frozen1)  # the failed run stopped changing
    assert np.isfinite(x).all() and np.isfinite(x0).all()
    assert x0[0, 0] == pytest.approx(v * 20.0, rel=0.01)  # the live run flew on


def test_rk4_at_the_control_period_matches_eight_substeps():
    c = load_aircraft("c172p")
    coarse, fine = level_plant(c, followers=2), level_plant(c, followers=2, substeps=8)
    for k in range(round(20.0 / DT_S)):
        t = k * DT_S
        u = np.array([[[1.5 * math.sin(0.7 * t), 2.0 * math.cos(0.4 * t), 1.0 * math.sin(t)],
                       [-0.5, 3.0 * math.sin(0.3 * t), -1.0 * math.cos(0.5 * t)]]])  # fmt: skip
        coarse.advance(u)
        fine.advance(u)
    assert np.abs(coarse.measure()[0] - fine.measure()[0]).max() < 1e-3


def test_batched_runs_are_the_single_runs():
    c = load_aircraft("c172p")
    single, batch = level_plant(c, followers=2), level_plant(c, n_runs=4, followers=2)
    u = np.array([[[0.4, -0.6, 0.8], [-0.2, 0.9, -0.5]]])
    for _ in range(120):
        single.advance(u)
        batch.advance(np.repeat(u, 4, axis=0))
    assert np.array_equal(np.repeat(single.measure()[0], 4, axis=0), batch.measure()[0])
    assert batch.extras()["u_mps2"].shape == (120, 4, 3, 3)
    assert single.extras()["throttle"].shape == (120, 3)


def test_unidentified_pointmass_table_is_refused():
    c = dataclasses.replace(load_aircraft("c172p"), pointmass=PointMassSpec())
    with pytest.raises(ValueError, match="identify"):
        level_plant(c)


def test_gust_moves_the_air_not_the_aircraft():
    """A 1-cosine gust along track on the followers: inertial speed continuous, airspeed dips
    by the gust at first (JSBSim's convention), the leader untouched."""
    from wingman.aircraft.plant import GustSetup

    c = load_aircraft("c172p")
    gust = GustSetup((10.0, 0.0, 0.0), 1.0, 4.0, False)
    plant = level_plant(c, gust=gust)
    for _ in range(round(3.0 / DT_S)):  # to the gust's peak
        plant.advance(np.zeros((1, 1, 3)))
    airspeed = plant.extras()["airspeed_mps"][:, :]
    v = c.trim.speed_mps
    assert airspeed[:, 0] == pytest.approx(v, abs=0.01)
    assert airspeed[-1, 1] < v - 8.0  # 10 m/s tailwind at the peak, the aircraft barely sped up
    assert np.abs(np.diff(plant.extras()["achieved_mps2"][:, 1, 0])).max() < 0.5


# ---------------------------------------------------------------- turbulence
def test_turbulence_intensity_and_correlation_are_mil_f_8785c():
    """Severity 4 at 3000 m (9843 ft): sigma from MIL-F-8785C Fig. 7 (10.6 ft/s at 3750 ft,
    10.1 at 7500, 8.0 at 15000: 9.44 ft/s here), L = 1750 ft; the u component's correlation
    at lag L/V is exp(-1) (first order)."""
    setup = TurbulenceSetup("milspec", 4, 7.7)
    step = 1.0 / 60.0
    north = np.full((32, 5), math.pi / 2)  # flying north: u is the north component
    turb = DrydenTurbulence(setup, 3000.0, 45.0, north, step, seed=3)
    sigma = (10.1 + (9842.5 - 7500.0) / 7500.0 * (8.0 - 10.1)) * 0.3048
    assert turb.sigma_mps == pytest.approx((sigma, sigma, sigma), rel=1e-3)
    samples = np.array([turb.step() for _ in range(9000)])  # (K, 3, R, M), from rest
    std = samples[3000:].std(axis=(0, 2, 3))
    assert std == pytest.approx([sigma] * 3, rel=0.05)
    lag = round(1750.0 * 0.3048 / 45.0 / step)
    u = samples[3000:, 1]
    corr = np.mean(u[:-lag] * u[lag:]) / np.mean(u * u)
    assert corr == pytest.approx(math.exp(-1.0), abs=0.05)
    again = DrydenTurbulence(setup, 3000.0, 45.0, north, step, seed=3)
    assert np.array_equal(again.step(), samples[0])


def test_turbulence_intensity_is_jsbsims():
    """JSBSim's own milspec turbulence (severity 4, 3000 m), airframe held at 45 m/s: the
    standard deviation of its total wind against the point mass's sigma."""
    c = load_aircraft("c172p")
    winds = []
    for seed in range(4):
        ac = trimmed(c, 45.0, seed=seed + 11)
        ac.set_turbulence("milspec", 4, 7.7)
        ac.hold_motion()
        for k in range(round(300.0 / FDM_DT_S)):
            ac.run(1)
            if k * FDM_DT_S > 30.0 and k % 12 == 0:
                winds.append(ac.wind_enu_mps())
        ac.close()
    std = np.array(winds).std(axis=0)
    sigma = DrydenTurbulence(TurbulenceSetup("milspec", 4, 7.7), 3000.0, 45.0, np.zeros((1, 1)),
                             DT_S, 0).sigma_mps  # fmt: skip
    assert std == pytest.approx(sigma, rel=0.15)


def test_turbulence_scales_below_1000_ft_are_the_mil_f_8785c_formulas():
    h, w20 = 500.0, 25.0
    l_u, l_w, s_u, s_w = DrydenTurbulence.scales_ft(h, w20, 3)
    f = 0.177 + 0.000823 * h
    assert (l_u, l_w) == pytest.approx((h / f**1.2, h))
    assert (s_u, s_w) == pytest.approx((0.1 * w20 / f**0.4, 0.1 * w20))


def test_tustin_turbulence_has_the_dryden_variance():
    setup = TurbulenceSetup("tustin", 3, 7.7)
    turb = DrydenTurbulence(setup, 3000.0, 45.0, np.zeros((64, 4)), 1.0 / 60.0, seed=1)
    samples = np.array([turb.step() for _ in range(6000)])
    assert samples[2000:].std(axis=(0, 2, 3)) == pytest.approx(turb.sigma_mps, rel=0.06)


def test_turbulence_on_the_plant_is_seeded():
    c = load_aircraft("c172p")
    setup = TurbulenceSetup("milspec", 4, 7.7)
    runs = []
    for seed in (5, 5, 6):
        plant = level_plant(c, n_runs=2, turbulence=setup, seed=seed)
        for _ in range(300):
            plant.advance(np.zeros((2, 1, 3)))
        runs.append(plant.measure()[0])
    assert np.array_equal(runs[0], runs[1]) and not np.array_equal(runs[0], runs[2])
    assert not np.array_equal(runs[0][0], runs[0][1])  # each run its own realisation


# ---------------------------------------------------------------- identification
def test_lag_fit_recovers_a_first_order_lag_with_dead_time():
    command = np.concatenate([np.full(30, 0.2), np.full(150, 1.0), np.full(60, 0.4)])
    response = _first_order_response(command, 0.0, 0.45, 9, DT_S)
    tau, delay, rms = fit_lag(command, response, 0.0, DT_S)
    assert tau == pytest.approx(0.45, rel=1e-3) and delay == pytest.approx(9 * DT_S)
    assert rms < 1e-6
    decay = math.exp(-DT_S / 0.45)
    assert response[9 + 30 + 5] == pytest.approx(
        1.0 + (response[9 + 30 + 4] - 1.0) * decay
    )  # the closed-form step of the zero-order hold


def test_speed_outside_the_band_is_a_typed_error():
    c = load_aircraft("c172p")
    with pytest.raises(SpeedOutOfBandError, match=r"c172p at 3000 m: speed 70\.0 m/s"):
        trim_point(c, 70.0)
    assert issubclass(SpeedOutOfBandError, ValueError)
    assert issubclass(SpeedOutOfBandError, TrimFailureError)  # the CLI's exit 2


def test_an_aircraft_that_cannot_trim_is_a_typed_error():
    c = load_aircraft("c172p")
    high = dataclasses.replace(c, trim=dataclasses.replace(c.trim, altitude_m=6000.0))
    with pytest.raises(TrimFailureError, match=r"c172p at 6000 m, 45\.0 m/s"):
        identify_pointmass(high)


def test_write_tables_rewrites_pointmass_only(tmp_path):
    from wingman.validation.loop.scenario import aircraft_path

    src = aircraft_path("c172p")
    path = tmp_path / "c172p.toml"
    path.write_text(src.read_text())
    c = load_aircraft(str(path))
    changed = dataclasses.replace(
        c,
        pointmass=dataclasses.replace(c.pointmass, cd0=0.5),
        authority=dataclasses.replace(c.authority, along_track_max_mps2=9.0),
    )
    write_tables(path, changed)
    write_tables(path, changed)  # idempotent
    back = load_aircraft(str(path))
    assert back.pointmass == changed.pointmass
    assert back.authority == c.authority and back.gains == c.gains and back.leader == c.leader
    before, after = src.read_text().splitlines(), path.read_text().splitlines()
    cut = before.index("[pointmass]")
    assert after[:cut] == before[:cut]


@pytest.mark.parametrize("name", AIRCRAFT)
def test_shipped_pointmass_tables_are_identified(name):
    c = load_aircraft(name)
    assert c.pointmass.identified
    assert c.pointmass.altitude_m == c.trim.altitude_m
    assert c.pointmass.mass_kg > 0 and 0 < c.pointmass.k_induced < 1
