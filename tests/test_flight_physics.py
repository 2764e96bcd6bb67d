"""Flight physics a flight-test engineer would sign (issue 25).

Envelope protections by priority, stall limits from the airframe, the rotating Earth's apparent
gravity, steady wind on every plant, the loading, and the saved runs. Each check holds the code
against JSBSim or a closed form.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from wingman.aircraft.adapter import AircraftState, JSBSimAircraft
from wingman.aircraft.earth import G0_MPS2, ApparentGravity, apparent_gravity_enu
from wingman.aircraft.inner_loops import InnerLoops, nested_band
from wingman.aircraft.inversion import invert
from wingman.aircraft.wind import SteadyWind
from wingman.validation.loop import flight
from wingman.validation.loop.scenario import (
    ScenarioError,
    builtin_aircraft,
    builtin_names,
    load_aircraft,
    load_scenario,
)
from wingman.validation.loop.simulate import simulate

AIRCRAFT = builtin_aircraft()
LAT, LON = math.radians(47.0), math.radians(8.0)
FDM_DT_S = 1.0 / 120.0
OVERSHOOT_DEG = 1.5  # what the alpha limiter may let through above the protection alpha


def trimmed(name: str, heading_deg: float = 90.0) -> JSBSimAircraft:
    c = load_aircraft(name)
    t = c.trim
    return JSBSimAircraft(
        c.model, FDM_DT_S, LAT, LON, t.altitude_m, t.speed_mps, math.radians(heading_deg),
        t.mixture, 1, c.loading, trim_solver=t.solver,
    )  # fmt: skip


def v_unit(s: AircraftState) -> np.ndarray:
    """Unit vector of the horizontal velocity."""
    v = np.array(s.v_enu_mps[:2])
    return v / np.linalg.norm(v)


def no_failure_checks(config):
    """The aircraft with its failure limits out of reach (the protections unchanged)."""
    lim = dataclasses.replace(
        config.limits, vne_cas_mps=399.0, fail_load_factor=19.0, fail_bank_deg=179.0,
        floor_agl_m=0.0,
    )  # fmt: skip
    stall = dataclasses.replace(config.stall, alpha_deg=89.0, speed_1g_cas_mps=0.01)
    return dataclasses.replace(config, limits=lim, stall=stall)


# ---------------------------------------------------------------- the rotating Earth
@pytest.mark.parametrize("heading_deg", [90.0, 270.0, 0.0])
def test_level_flight_command_is_jsbsims_specific_force(heading_deg):
    """JSBSim trimmed level (east, west, north): its specific force is -g_app of the closed
    form (J2 gravitation, centrifugal and Coriolis terms), to 3e-4 m/s^2 (the trim's
    following of the Earth's curvature, V^2/R = 3e-4, and its residual); so u = 0 inverts to
    the lift JSBSim flies. The Eotvos effect is there: 9.7945 flying east, 9.8034 west."""
    ac = trimmed("c172p", heading_deg)
    s = ac.read()
    g = apparent_gravity_enu(s.lat_rad, s.lon_rad, s.alt_m, s.v_enu_mps)
    np.testing.assert_allclose(s.specific_force_enu_mps2, -g, atol=3e-4)
    a_t, n, phi = invert((0.0, 0.0, 0.0), s.v_air_enu_mps, ac.gravity.at(s.v_enu_mps))
    assert abs(a_t) < 1e-3  # no thrust change
    # the bank that holds the track against the horizontal Coriolis term (4.8 mm/s^2, 0.03 deg)
    assert abs(phi) == pytest.approx(abs(g[0] * v_unit(s)[1] - g[1] * v_unit(s)[0]) / 9.8, abs=2e-5)
    assert n * G0_MPS2 == pytest.approx(np.linalg.norm(s.specific_force_enu_mps2), abs=3e-4)
    expected_up = {90.0: 9.7945, 270.0: 9.8034, 0.0: 9.7990}[heading_deg]
    assert -g[2] == pytest.approx(expected_up, abs=2e-4)
    ac.close()


def test_gravitation_falls_with_height_as_jsbsims():
    """The inverse-square change of gravitation the point mass takes, against JSBSim's own
    gravity 500 m above and below the trim altitude."""
    gravity = ApparentGravity.at_point(LAT, LON, 3000.0)
    for dh in (-500.0, 500.0):
        ac = trimmed("c172p")
        ac.place(3000.0 + dh, 45.0, 0.05)
        ac.read()
        assert gravity.gravitation_at(dh) == pytest.approx(ac.state.gravitation_mps2, abs=2e-5)
        ac.close()


def test_small_signal_vertical_residual_is_under_6_cm_on_c172p():
    """With the apparent gravity, the c172p's converged small-signal error is centimetres
    (0.17-0.23 m up with the gravitation alone, the 0.016 m/s^2 it missed over K_i f_p)."""
    s = load_scenario("small-signal")
    run = flight.fly_alone(s, load_aircraft("c172p"))
    assert run.failure is None
    t, e = run.t_s, run.sigma[..., :3]
    late = (t >= 40.0) & (t <= 60.0)
    assert np.abs(e[late, :, 2].mean(axis=0)).max() < 0.06
    assert np.linalg.norm(e[int(np.searchsorted(t, 60.0 - 1e-9))], axis=-1).max() < 0.06


# ---------------------------------------------------------------- envelope priorities
def test_nested_band_keeps_the_lower_priority_inside_the_higher():
    assert nested_band(1.36, 2.0, 0.3, 0.5) == (0.5, 0.5)  # the path floor gives way to alpha
    assert nested_band(0.2, 0.4, 0.3, 1.8) == (0.3, 0.4)
    assert nested_band(0.9, 0.7, 0.3, 1.8) == (0.9, 0.9)  # within a band the floor wins


def test_alpha_limit_bounds_the_load_factor_when_the_path_floor_asks_more():
    """The gust's case: a deceleration is wanted (so no dive: gamma_lo = 0) while an updraft
    puts the air path 8 deg below the horizon; the path floor asks for n = 1.3 but alpha is at
    its protection: the band stays at what the protection alpha gives now."""
    c = load_aircraft("c172p")
    loops = InnerLoops(c, {"aileron": 0, "elevator": 0, "rudder": 0, "throttle": 0.5}, 1 / 60,
                       ApparentGravity.at_point(LAT, LON, 3000.0), 1088.6)  # fmt: skip
    gamma = math.radians(-8.0)
    v = 30.0
    s = AircraftState(
        v_enu_mps=(v, 0.0, 0.0), v_air_enu_mps=(v * math.cos(gamma), 0.0, v * math.sin(gamma)),
        airspeed_mps=v, cas_mps=26.0, alpha_rad=math.radians(12.5), load_factor=0.8,
        qbar_pa=0.5 * 1.225 * 26.0**2, gravitation_mps2=9.8146,
    )  # fmt: skip
    lo, hi = loops._load_band(s, 0.0, -3.0, 9.79)
    alpha_ceiling = 0.8 + loops.lift_gain * s.qbar_pa * math.radians(12.0 - 12.5)
    assert hi == pytest.approx(alpha_ceiling) and lo <= hi < 0.8


def test_gust_alpha_stays_within_the_protection_on_c172p():
    """The paper's gust with the failure checks off: every aircraft's alpha within
    OVERSHOOT_DEG of the protection alpha (with the path floor first it reached 32 deg)."""
    c = load_aircraft("c172p")
    run = flight.fly_alone(load_scenario("gust", {"criterion.cap_s": 30.0}), no_failure_checks(c))
    assert np.degrees(run.extras["alpha_rad"]).max() < c.limits.alpha_max_deg + OVERSHOOT_DEG


def test_a_run_without_logs_flies_and_clips_as_the_logged_one():
    """``logs=False`` (the margins' runs) reads only the clipped flags: the same flags, states
    and verdict as the logged run, on a gust whose protections clip."""
    c = load_aircraft("c172p")
    s = load_scenario("gust", {"simulation.horizon_s": 12.0, "criterion.cap_s": 12.0})
    logged, bare = (flight.fly_alone(s, c, "jsbsim", logs) for logs in (True, False))
    assert set(bare.extras) == {"clipped"}
    assert logged.extras["clipped"].any()
    np.testing.assert_array_equal(bare.extras["clipped"], logged.extras["clipped"])
    np.testing.assert_array_equal(bare.x, logged.x)
    assert bare.verdict.as_dict() == logged.verdict.as_dict()


def nose_down_stop_rad(name: str) -> float:
    """The elevator's deflection at full nose-down command (rad), read from the model itself."""
    ac = trimmed(name)
    ac.fdm["fcs/pitch-trim-cmd-norm"] = 0.0
    ac.fdm["fcs/elevator-cmd-norm"] = 1.0
    for _ in range(120):  # 1 s: every model's actuator is at its stop
        ac.fdm.run()
    stop = float(ac.fdm["fcs/elevator-pos-rad"])
    ac.close()
    return stop


@pytest.mark.parametrize("name", AIRCRAFT)
def test_the_logged_elevator_is_its_deflection_on_every_model(name):
    """The saved and logged surface positions are radians every model writes (the c172x
    writes no normalised position: it was logged as 0)."""
    stop = nose_down_stop_rad(name)
    assert 0.05 < stop < 0.8  # nose-down is trailing edge down, positive, a few tens of degrees
    s = load_scenario("small-signal", {"simulation.horizon_s": 2.0, "criterion.cap_s": 2.0})
    ex = flight.fly_alone(s, load_aircraft(name)).extras
    assert np.ptp(ex["elevator_rad"][:, 1]) > 1e-4  # the follower's elevator moves
    assert np.abs(ex["elevator_rad"]).max() <= stop + 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("name", AIRCRAFT)
def test_no_builtin_scenario_takes_alpha_past_the_protection(name):
    """Every built-in scenario on every airframe, failure checks off: alpha within
    OVERSHOOT_DEG of the protection alpha, except while the elevator is at its nose-down stop
    (what the protection can do is then done: the J3Cub in the paper's gust, at 13.5 m/s)."""
    c = no_failure_checks(load_aircraft(name))
    limit = c.limits.alpha_max_deg + OVERSHOOT_DEG
    stop = nose_down_stop_rad(name)
    for scenario in builtin_names():
        s = load_scenario(scenario, {"criterion.cap_s": 60.0})
        try:
            flight.check_flyable(s, c)
        except ScenarioError:
            continue  # refused at the door for this airframe (a turn it cannot bank, ...)
        ex = flight.fly_alone(s, c).extras
        alpha = np.degrees(ex["alpha_rad"])
        for i in np.flatnonzero(alpha.max(axis=0) > limit):  # then the elevator was at its stop
            k = int(np.argmax(alpha[:, i]))  # within the second before the peak
            assert ex["elevator_rad"][max(0, k - 60) : k + 1, i].max() >= stop - 1e-3, (
                scenario,
                i,
                alpha[k, i],
            )


# ---------------------------------------------------------------- stall, speeds, loading
@pytest.mark.parametrize("name", AIRCRAFT)
def test_loading_sets_jsbsims_mass_and_the_stall_is_below_the_band(name):
    c = load_aircraft(name)
    ac = trimmed(name)
    assert ac.mass_kg == pytest.approx(c.loading.mass_kg, abs=0.1)
    assert c.stall.weight_n == pytest.approx(ac.mass_kg * ac.gravity.up_mps2, rel=1e-3)
    ac.close()
    assert c.stall.speed_1g_cas_mps < c.limits.speed_min_cas_mps
    assert c.limits.alpha_max_deg < c.stall.alpha_deg


def test_stall_table_is_what_identify_measures_on_jsbsim():
    from wingman.aircraft.identify import measure_stall

    c = load_aircraft("c172p")
    stall, report = measure_stall(c)
    assert stall == c.stall
    cl = np.array(report["lift_curve"]["cl"])
    alphas = np.array(report["lift_curve"]["alpha_deg"])
    assert cl.max() == pytest.approx(stall.cl_max, abs=0.01)  # the first maximum is the top
    assert alphas[np.argmax(cl)] == pytest.approx(stall.alpha_deg, abs=0.5)


def test_a_heavier_aircraft_stalls_at_a_higher_speed():
    from wingman.aircraft.envelope import stall_speed_cas_mps

    st = load_aircraft("c172p").stall
    assert stall_speed_cas_mps(st, 1.0, st.weight_n) == st.speed_1g_cas_mps
    assert stall_speed_cas_mps(st, 2.0, st.weight_n) == pytest.approx(
        math.sqrt(2) * st.speed_1g_cas_mps
    )
    assert stall_speed_cas_mps(st, 1.0, 1.21 * st.weight_n) == pytest.approx(
        1.1 * st.speed_1g_cas_mps
    )


def test_a_mass_factor_loads_jsbsim_and_the_point_mass():
    from wingman.aircraft.plant import loaded

    c = load_aircraft("c172p")
    heavy, light = loaded(c, 1.1), loaded(c, 0.9)
    assert sum(heavy.payload_kg) + sum(heavy.fuel_kg) == pytest.approx(
        sum(c.loading.payload_kg) + sum(c.loading.fuel_kg) + 0.1 * c.loading.mass_kg
    )
    assert min(light.payload_kg) >= 0 and light.mass_kg == pytest.approx(0.9 * c.loading.mass_kg)
    with pytest.raises(ValueError, match="payload and fuel"):
        loaded(c, 0.5)


# ---------------------------------------------------------------- steady wind
def test_wind_profiles_are_the_power_and_log_laws():
    w = SteadyWind(10.0, 270.0, "power", 10.0, 1.0 / 7.0)
    assert w.at(10.0) == pytest.approx([10.0, 0.0, 0.0], abs=1e-12)  # from the west: to the east
    assert w.speed_at(1280.0) == pytest.approx(20.0)  # 128 = 2^7
    log = SteadyWind(8.0, 0.0, "log", 10.0, roughness_m=0.1)
    assert log.speed_at(100.0) == pytest.approx(8.0 * math.log(1000.0) / math.log(100.0))
    assert log.at(10.0) == pytest.approx([0.0, -8.0, 0.0], abs=1e-12)  # from the north: south


def test_a_uniform_wind_carries_the_ideal_model_and_leaves_its_errors():
    calm = simulate(load_scenario("small-signal"))[0]
    windy = simulate(load_scenario("crosswind"))[0]
    np.testing.assert_allclose(windy.sigma, calm.sigma, atol=1e-9)
    air = simulate(load_scenario("crosswind", {"leader.reference": "air"}))[0]
    assert air.x0[-1, 4] == pytest.approx(-10.0)  # the leader's track drifts south with the air
    np.testing.assert_allclose(air.sigma, calm.sigma, atol=1e-9)


@pytest.mark.parametrize("plant", ["jsbsim", "pointmass"])
def test_crosswind_on_the_aircraft_plants_holds_the_ground_track_or_drifts(plant):
    """10 m/s from the north on the c172p: the ground-referenced leader keeps its track, flying
    46.1 m/s through the air crabbed 12.5 deg; on the air reference it flies 45 m/s and its
    track turns 12.5 deg south. The formation converges either way."""
    c = load_aircraft("c172p")
    for reference, track_deg, airspeed in (
        ("ground", 0.0, math.hypot(45, 10)),
        ("air", -12.53, 45.0),
    ):
        s = load_scenario(
            "crosswind",
            {"leader.reference": reference, "simulation.horizon_s": 40.0, "criterion.cap_s": 40.0},
        )
        run = flight.fly_alone(s, c, plant)
        assert run.failure is None and run.verdict.end_error_m < 0.1
        v = run.x0[-1, 3:]
        assert math.degrees(math.atan2(v[1], v[0])) == pytest.approx(track_deg, abs=0.3)
        assert run.extras["airspeed_mps"][-1, 0] == pytest.approx(airspeed, abs=0.2)


def test_a_tailwind_that_takes_the_leader_below_its_band_is_refused():
    c = load_aircraft("c172p")
    s = load_scenario("small-signal", {"wind.speed_mps": 13.0, "wind.from_deg": 270.0})
    with pytest.raises(ScenarioError, match="speed band"):
        flight.check_flyable(s, c)
    flight.check_flyable(dataclasses.replace(
        s, leader=dataclasses.replace(s.leader, reference="air")
    ), c)  # fmt: skip


def test_margins_wind_and_mass_axes():
    from wingman.validation.studies.margins import applies, axis_overrides, parse_axes

    s = load_scenario("small-signal")
    axes = parse_axes(["wind", "mass"], s, 1.8)
    assert [a.label for a in axes] == ["wind:head", "wind:tail", "wind:left", "wind:right", "mass"]
    tail = axis_overrides(axes[1], 8.0, s)
    assert tail["wind.from_deg"] == pytest.approx(270.0)  # the leader flies east
    assert tail["leader.reference"] == "air"
    assert axis_overrides(axes[2], 5.0, s)["wind.from_deg"] == pytest.approx(180.0)  # blows north
    assert not applies(axes[4], "ideal") and applies(axes[4], "c172p")
    with pytest.raises(ScenarioError, match="wind takes"):
        parse_axes(["wind:up"], s, 1.8)


# ---------------------------------------------------------------- saved runs
def test_a_saved_run_has_the_columns_to_diagnose_it(tmp_path):
    import pandas as pd

    s = load_scenario("gust", {"simulation.horizon_s": 8.0, "criterion.cap_s": 8.0})
    flight.fly_result(s, load_aircraft("c172p"), tmp_path)
    table = pd.read_csv(tmp_path / "jsbsim.csv")
    for i in range(5):
        for col in ("airspeed_mps", "cas_mps", "alpha_rad", "beta_rad", "bank_rad", "pitch_rad",
                    "load_factor", "throttle", "elevator_rad", "aileron_rad", "rudder_rad", "n_c",
                    "a_t_c_mps2", "phi_c_rad", "wind_steady_north_mps", "wind_gust_up_mps",
                    "wind_turbulence_east_mps"):  # fmt: skip
            assert f"uav{i}_{col}" in table.columns, col
    assert table["uav1_wind_gust_up_mps"].max() > 6.0  # the paper's 8 m/s up at 7.5 s
    text = (tmp_path / "jsbsim.csv").read_text()
    assert "e+0" not in text.splitlines()[5]  # %.6g, not %.18e
    assert (tmp_path / "ideal.csv").exists()
