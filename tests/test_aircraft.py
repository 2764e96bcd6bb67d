import dataclasses
import json
import math
import os
import tempfile

import jsbsim
import numpy as np
import pytest
from wingman.aircraft.adapter import PROPERTIES, JSBSimAircraft, new_fdm
from wingman.aircraft.frames import EnuFrame
from wingman.aircraft.identify import acceleration_step, rise_time_s, step_size_mps2
from wingman.aircraft.inner_loops import InnerLoops, system_parameters
from wingman.aircraft.inversion import forward, invert
from wingman.aircraft.plant import JSBSimPlant
from wingman.validation.cli import main
from wingman.validation.loop.flight import adapt_to_aircraft, fly, jsbsim_factory
from wingman.validation.loop.parts import plant_parts
from wingman.validation.loop.plants import one_minus_cosine_mps
from wingman.validation.loop.scenario import (
    GustSpec,
    ScenarioError,
    builtin_aircraft,
    load_aircraft,
    load_scenario,
)

AIRCRAFT = builtin_aircraft()
LAT, LON = math.radians(47.0), math.radians(8.0)


def trimmed(name: str, seed: int = 1) -> JSBSimAircraft:
    c = load_aircraft(name)
    return JSBSimAircraft(
        c.model,
        1 / 120,
        LAT,
        LON,
        c.trim.altitude_m,
        c.trim.speed_mps,
        math.radians(90.0),
        c.trim.mixture,
        seed,
        trim_solver=c.trim.solver,
    )


def test_supported_aircraft():
    assert {"c172p", "c172x", "J3Cub", "aerosonde"} <= set(AIRCRAFT)


@pytest.mark.parametrize("name", AIRCRAFT)
def test_every_property_name_is_in_the_catalogue(name):
    fdm = new_fdm(load_aircraft(name).model, 1 / 120)
    catalogue = {line.split(" (")[0] for line in fdm.query_property_catalog("").splitlines()}
    missing = sorted(p for p in PROPERTIES.values() if p not in catalogue)
    assert missing == []


@pytest.mark.parametrize("name", AIRCRAFT)
def test_trim_holds_speed_and_altitude(name):
    c = load_aircraft(name)
    ac = trimmed(name)
    ac.write_controls(**ac.trim_controls)
    ac.run(600)
    s = ac.read()
    assert abs(s.airspeed_mps - c.trim.speed_mps) < 0.5
    assert abs(s.alt_m - c.trim.altitude_m) < 5.0
    ac.close()


@pytest.mark.parametrize("name", AIRCRAFT)
def test_inner_loop_system_computes_what_the_python_loops_compute(name):
    # Integration suspended, JSBSim runs the system once on exactly the state Python read; the
    # aircraft then flies the Python controls, so both integrators see the same history.
    c = load_aircraft(name)
    ac = trimmed(name)
    dt = 1 / 60
    ac.engage_inner_loops(system_parameters(c, ac.trim_controls, dt, ac.gravity, ac.mass_kg))
    reference = InnerLoops(c, ac.trim_controls, dt, ac.gravity, ac.mass_kg)
    rng = np.random.default_rng(3)
    names = ("aileron", "elevator", "rudder", "throttle")
    worst, clipped = 0.0, []
    for k in range(240):
        u = rng.normal(0.0, 3.0 if k % 2 else 0.2, 3)  # large ones clip, small ones do not
        s = ac.read()
        expected = reference.step(u, s)
        ac.fdm.suspend_integration()
        ac.command(*u)
        ac.fdm.run()
        got = [ac.fdm[PROPERTIES[k]] for k in names]
        f_e, f_n, f_u, was_clipped, clip = ac.loop_report()[:5]
        ac.fdm.resume_integration()
        worst = max(
            worst,
            *(abs(a - b) for a, b in zip(got, expected, strict=True)),
            *(abs(a - b) for a, b in zip((f_e, f_n, f_u), s.specific_force_enu_mps2, strict=True)),
            abs(clip - reference.clip_mps2),
        )
        assert bool(was_clipped) == reference.clipped
        clipped.append(reference.clipped)
        ac.write_controls(*expected)
        ac.run(2)
    ac.close()
    assert worst < 1e-12
    assert 0.1 < np.mean(clipped) < 0.9  # both branches of the protection were exercised


def test_a_flying_aircraft_keeps_no_folder_and_leaves_the_wheels_files(tmp_path, monkeypatch):
    wheel = os.path.join(jsbsim.get_default_root_dir(), "aircraft", "J3Cub")
    before = sorted(os.walk(wheel))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    ac = trimmed("J3Cub")  # its model links the wheel's Engines and Systems folders
    ac.run(10)
    assert os.listdir(tmp_path) == []  # a killed process leaves nothing behind
    ac.close()
    assert sorted(os.walk(wheel)) == before


def test_the_models_own_outputs_are_off(tmp_path, monkeypatch):
    """The c172x's XML asks for a CSV file at 10 Hz and two sockets; none of them may run."""
    root = jsbsim.get_default_root_dir()  # where JSBSim would write the CSV file

    def files():
        return {e.name: e.stat().st_mtime_ns for e in os.scandir(root) if e.is_file()}

    monkeypatch.chdir(tmp_path)
    before = files()
    ac = trimmed("c172x")
    ac.run(240)
    ac.close()
    assert files() == before
    assert list(tmp_path.iterdir()) == []


def test_inner_loop_parameters_and_choice_are_checked():
    ac = trimmed("c172p")
    with pytest.raises(KeyError, match="no parameter 'bank-gain'"):
        ac.engage_inner_loops({"bank-gain": 1.0})
    ac.close()
    with pytest.raises(ValueError, match="inner_loops must be one of"):
        fly(load_scenario("small-signal"), load_aircraft("c172p"), inner_loops="fortran")


def test_python_reference_loops_fly_the_same_formation():
    s = load_scenario("small-signal", {"simulation.horizon_s": 30.0})
    c = load_aircraft("c172p")
    system, _ = fly(s, c)
    python, _ = fly(s, c, inner_loops="python")
    assert system.failure is None and python.failure is None
    # The system sees the attitude one JSBSim step (1/120 s) later than Python reads it; the
    # criterion may end the two runs at different half windows past the horizon.
    k = min(len(system.t_s), len(python.t_s))
    gap = np.abs(system.x[:k, :, :3] - python.x[:k, :, :3]).max()
    assert gap < 0.5, gap


def test_inversion_then_forward_is_the_identity():
    rng = np.random.default_rng(3)
    for _ in range(200):
        u = rng.normal(scale=4.0, size=3)
        v = rng.normal(scale=8.0, size=3) + np.array([30.0, -20.0, 0.0])
        a_t, n, phi = invert(u, v)
        np.testing.assert_allclose(forward(a_t, n, phi, v), u, atol=1e-9)


def test_inversion_of_level_flight_and_a_left_turn():
    assert invert([0, 0, 0], [50, 0, 0]) == pytest.approx((0.0, 1.0, 0.0))
    _, n, phi = invert([0, 9.80665, 0], [50, 0, 0])  # 1 g to the north while flying east
    assert phi == pytest.approx(-math.pi / 4) and n == pytest.approx(math.sqrt(2))


def test_enu_round_trip_and_jsbsim_distance_from_start():
    frame = EnuFrame(LAT, LON, 0.0)
    p = np.array([1234.0, -987.0, 3000.0])
    np.testing.assert_allclose(frame.from_geodetic(*frame.to_geodetic(p)), p, atol=1e-6)
    ac = trimmed("c172p")
    s = ac.read()
    start = np.array(frame.from_geodetic(s.lat_rad, s.lon_rad, s.alt_m))
    ac.write_controls(**ac.trim_controls)
    ac.run(120 * 30)
    s = ac.read()
    moved = np.array(frame.from_geodetic(s.lat_rad, s.lon_rad, s.alt_m)) - start
    jsb = ac.fdm[PROPERTIES["distance_from_start_m"]]
    assert np.linalg.norm(moved[:2]) == pytest.approx(jsb, rel=2e-3)
    assert moved[0] == pytest.approx(45.0 * 30, rel=0.01)  # flying east at 45 m/s


def test_jsbsim_gust_is_the_papers_one_minus_cosine_on_each_axis():
    # the paper's d_nu = (1/2) [15, 10, 8] (1 - cos(2 pi t / 5)): east, north, up
    ac = trimmed("c172p")
    ac.write_controls(**ac.trim_controls)
    peak = np.array([15.0, 10.0, 8.0])
    ac.arm_gust(peak, 5.0)
    ac.start_gust()
    worst = np.zeros(3)
    for k in range(1, 721):
        ac.run(1)
        for axis in range(3):
            g = GustSpec(amplitude_mps=peak[axis], start_s=0.0, duration_s=5.0)
            err = abs(ac.wind_enu_mps()[axis] - float(one_minus_cosine_mps(k / 120, g)))
            worst[axis] = max(worst[axis], err)
    assert np.all(worst < 0.2), worst  # one integration step of offset at most


@pytest.mark.parametrize("name", AIRCRAFT)
@pytest.mark.parametrize("axis", [0, 1, 2], ids=["along", "lateral", "vertical"])
def test_acceleration_step_rises_63_percent_within_1_5_s(name, axis):
    c = load_aircraft(name)
    step = step_size_mps2(c, axis)
    t, a = acceleration_step(c, axis, step, seconds=3.0)
    assert rise_time_s(t, a, step) <= 1.5


def test_control_period_must_be_a_multiple_of_the_jsbsim_step():
    s = load_scenario("small-signal", {"simulation.rate_hz": 50})
    with pytest.raises(ScenarioError, match="does not divide the JSBSim rate of 120 Hz"):
        fly(s, load_aircraft("c172p"))  # refused at the door, before any FDM is built
    with pytest.raises(ValueError, match="integer multiple"):  # and by the plant itself
        JSBSimPlant(
            load_aircraft("c172p"),
            s.leader_initial(),
            s.followers_initial(),
            1 / 50,
            1 / 120,
            [0] * 5,
        )


def test_small_signal_on_c172p_converges():
    jsb, _ = fly(load_scenario("small-signal"), load_aircraft("c172p"))
    assert jsb.failure is None
    final = np.linalg.norm(jsb.sigma[-1, :, :3], axis=-1).max()
    assert final < 2.0, final


def test_paper_on_c172p_stays_in_the_envelope_and_converges():
    jsb, _ = fly(load_scenario("paper"), load_aircraft("c172p"))
    assert jsb.failure is None
    err = np.linalg.norm(jsb.sigma[:, :, :3], axis=-1).max(axis=1)
    assert err[-1] < 5.0, err[-1]


def test_same_seed_same_series_and_turbulence_is_seeded():
    s = load_scenario("turbulence", {"simulation.horizon_s": 15.0})
    c = load_aircraft("c172p")
    a, _ = fly(s, c)
    b, _ = fly(s, c)
    np.testing.assert_array_equal(a.x, b.x)
    other, _ = fly(
        load_scenario("turbulence", {"simulation.horizon_s": 15.0, "simulation.seed": 9}), c
    )
    assert not np.array_equal(a.x, other.x)


def test_a_run_that_must_stall_fails_with_reason_stall():
    c = load_aircraft("c172p")
    # Protection off and a wrong thrust authority: the follower 600 m below is free to pull up
    # until it stalls.
    unprotected = dataclasses.replace(
        c,
        limits=dataclasses.replace(
            c.limits,
            climb_max_deg=60.0,
            speed_min_cas_mps=5.0,
            alpha_max_deg=40.0,
            load_factor_max=3.0,
        ),
        authority=dataclasses.replace(c.authority, along_track_max_mps2=100.0),
    )
    s = load_scenario(
        "small-signal",
        {
            "formation.initial_position_m": [
                [101.6, 104.7, 2400.0],
                [101.6, 295.3, 3000.0],
                [95.0, 200.0, 3000.0],
                [20.7, 200.0, 3000.0],
            ]
        },
    )
    jsb, _ = fly(s, unprotected)
    assert jsb.failure is not None and jsb.failure["reason"] == "stall"
    assert jsb.failure["aircraft"] == "UAV1"
    assert len(jsb.t_s) < s.n_steps + 1


def test_fly_cli_json(capsys, tmp_path):
    code = main(
        [
            "fly",
            "small-signal",
            "--aircraft",
            "J3Cub",
            "--json",
            "--set",
            "simulation.horizon_s=10",
            "--save",
            str(tmp_path),
        ]
    )
    res = json.loads(capsys.readouterr().out)
    assert code == 0
    for key in (
        "status",
        "failure",
        "aircraft",
        "iae",
        "itae",
        "final_error_m",
        "ideal",
        "fidelity",
    ):
        assert key in res
    assert res["status"] == "ok" and res["aircraft"] == "J3Cub"
    assert set(res["fidelity"]) == {
        "accel_tracking_rms_mps2",
        "clipping_rms_mps2",
        "inner_loop_tracking_rms_mps2",
        "max_deviation_m",
        "saturation_fraction",
    }
    assert (tmp_path / "jsbsim.csv").exists() and (tmp_path / "ideal.csv").exists()


def test_unknown_aircraft_is_exit_2(capsys):
    assert main(["fly", "small-signal", "--aircraft", "B52"]) == 2
    assert "unknown aircraft 'B52'" in capsys.readouterr().err


def test_a_gust_front_reaches_the_jsbsim_aircraft_in_along_wind_order():
    s = load_scenario(
        "paper",
        {
            "gust.amplitude_mps": 3.0,
            "gust.direction": [-1.0, 0.0, 0.0],
            "gust.front_speed_mps": 20.0,
            "gust.apply_to_leader": True,
            "gust.start_s": 2.0,
            "simulation.horizon_s": 6.0,
            "criterion.cap_s": 6.0,
        },
    )
    config = load_aircraft("c172p")
    adapted = adapt_to_aircraft(s, config)
    plant = jsbsim_factory(adapted, config)(plant_parts(adapted))
    try:
        for _ in range(adapted.n_steps):
            plant.advance(np.zeros((1, 4, 3)))
        start = plant._front.start_s
    finally:
        plant.close()
    # east to west: UAV0 and UAV1 (x = 200 m), UAV4 (100 m), UAV2 and UAV3 (0 m)
    assert start[0] == pytest.approx(2.0, abs=1 / 60 + 1e-9)  # the leader, within a step
    assert start[1] < start[4] < min(start[2], start[3])


def test_jsbsim_turbulence_takes_its_intensity_from_the_20ft_wind_low_and_the_severity_high():
    """The premise of the two turbulence axes (margins.applies): below 1000 ft above ground
    the severity changes nothing and the wind at 20 ft scales the turbulence; above 2000 ft
    the reverse."""
    c = load_aircraft("aerosonde")

    def rms_mps(alt_m: float, severity: int, wind_20ft_mps: float) -> np.ndarray:
        ac = JSBSimAircraft(c.model, 1 / 120, LAT, LON, alt_m, c.trim.speed_mps, 0.0,
                            c.trim.mixture, 3, trim_solver=c.trim.solver)  # fmt: skip
        ac.set_turbulence("milspec", severity, wind_20ft_mps)
        turb = []
        for _ in range(600):
            ac.run(1)
            turb.append([ac.fdm[f"atmosphere/turb-{k}-fps"] for k in ("north", "east", "down")])
        ac.close()
        return np.sqrt(np.mean(np.square(turb), axis=0))

    low = rms_mps(300.0, 2, 7.7)
    assert np.array_equal(rms_mps(300.0, 6, 7.7), low)
    assert rms_mps(300.0, 2, 15.4) == pytest.approx(2 * low, rel=0.02)
    high = rms_mps(3000.0, 2, 7.7)
    assert np.array_equal(rms_mps(3000.0, 2, 15.4), high)
    assert (rms_mps(3000.0, 6, 7.7) > 5 * high).all()


def test_each_turbulence_axis_is_searched_where_it_moves_the_turbulence():
    from wingman.validation.studies.margins import Axis, applies, axis_overrides, margins_result

    severity, wind = Axis("turbulence", None, 1, 7, 1), Axis("turbulence-wind", None, 0, 25, 0.5)
    assert [applies(severity, p) for p in ("ideal", "c172p", "J3Cub", "aerosonde")] == [
        False, True, True, False,
    ]  # fmt: skip
    assert [applies(wind, p) for p in ("ideal", "c172p", "pointmass:aerosonde", "aerosonde")] == [
        False, False, True, True,
    ]  # fmt: skip
    ov = axis_overrides(wind, 15.4, load_scenario("small-signal"))
    assert ov == {"turbulence.kind": "milspec", "turbulence.wind_20ft_mps": 15.4}
    with pytest.raises(ScenarioError, match=r"from the wind at\s+20 ft"):
        margins_result("small-signal", ["turbulence"], ["aerosonde"], workers=0)
