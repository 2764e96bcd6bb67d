"""Appendix A in true wind axes (issue 19, point 2): the frame of Eq. A3 from ``v_a = v - w``.

Lift and drag act in the wind axes of the air-relative velocity; the command stays the inertial
acceleration in ENU. The closed forms here are planar geometry written out independently of
:func:`aircraft.inversion.path_matrix`; the flights compare the wind-axes loops with the old
inertial-frame inversion (the Python reference loops fed the inertial velocity as their air
velocity, which is what they computed before).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from wingman.aircraft.adapter import PROPERTIES, JSBSimAircraft
from wingman.aircraft.inner_loops import InnerLoops, system_parameters
from wingman.aircraft.inversion import G_MPS2, air_velocity, forward, invert
from wingman.aircraft.plant import GustSetup
from wingman.aircraft.pointmass import PointMassPlant, forward_batched, invert_batched
from wingman.validation.loop.scenario import load_aircraft

LAT, LON = math.radians(47.0), math.radians(8.0)
FDM_DT_S = 1.0 / 120.0
DT_S = 1.0 / 60.0
V_EAST = np.array([45.0, 0.0, 0.0])  # level flight east at the c172p's trim speed
CROSSWIND = np.array([0.0, -10.0, 0.0])  # 10 m/s from the north (the air moves south)


def trimmed(name: str = "c172p") -> JSBSimAircraft:
    """The aircraft trimmed in calm air, flying east."""
    c = load_aircraft(name)
    return JSBSimAircraft(
        c.model, FDM_DT_S, LAT, LON, c.trim.altitude_m, c.trim.speed_mps, math.radians(90.0),
        c.trim.mixture, 1, trim_solver=c.trim.solver,
    )  # fmt: skip


def horizontal_axes(v_air: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors along the horizontal air-relative velocity and to its left (ENU)."""
    along = np.array([v_air[0], v_air[1], 0.0]) / math.hypot(v_air[0], v_air[1])
    return along, np.array([-along[1], along[0], 0.0])


# ---------------------------------------------------------------- the inversion, closed forms
@pytest.mark.parametrize(
    "wind",
    [(0.0, -10.0, 0.0), (0.0, 15.0, 0.0), (-8.0, 6.0, 0.0), (0.0, -10.0, 2.0), (5.0, -10.0, -1.5)],
)
def test_level_straight_flight_in_steady_wind_needs_zero_bank(wind):
    w = np.array(wind)
    v_air = V_EAST - w
    gamma_air = math.atan2(v_air[2], math.hypot(v_air[0], v_air[1]))
    a_t, n, phi = invert(np.zeros(3), v_air)
    assert phi == pytest.approx(0.0, abs=1e-12)
    assert n == pytest.approx(math.cos(gamma_air), abs=1e-12)  # 1 in a horizontal wind
    assert a_t == pytest.approx(G_MPS2 * math.sin(gamma_air), abs=1e-12)  # glide in rising air
    # Flown with the forces in the wind axes, that holds the inertial velocity.
    np.testing.assert_allclose(forward(a_t, n, phi, v_air), np.zeros(3), atol=1e-12)
    old = invert(np.zeros(3), V_EAST)  # the old inertial-frame inversion: (0, 1, 0)
    error = forward(*old, v_air)  # ... flown by the airframe, whose forces are in wind axes
    if wind[2] == 0.0:
        # u = 0 in a horizontal wind: Xi's left axis is horizontal in any frame and g e_z has no
        # component along it, so both frames give (0, 1, 0). The frames differ once u != 0 (below).
        assert old == pytest.approx((a_t, n, phi), abs=1e-12)
        np.testing.assert_allclose(error, np.zeros(3), atol=1e-12)
    else:
        # Vertical wind: the old frame's lift, normal to v_a, tilts along the horizontal v_a,
        # which a crosswind turns away from the track: an inertial acceleration, partly sideways.
        crab = math.atan2(v_air[1], v_air[0])  # v_a's azimuth off the track (east)
        sideways, along = error[1], error[0]
        assert np.linalg.norm(error) > 0.2
        assert sideways == pytest.approx(math.tan(crab) * along, rel=1e-9)  # along v_a's azimuth
        assert abs(sideways) > 0.05 and abs(along) > 0.05


@pytest.mark.parametrize("crosswind_mps", [-15.0, -10.0, 5.0, 12.0])
@pytest.mark.parametrize("u_along_mps2", [-0.8, 0.5, 1.0])
def test_speed_change_in_a_crosswind_banks_and_keeps_the_ground_track(crosswind_mps, u_along_mps2):
    """Thrust and drag act along ``v_a``, crabbed by ``delta`` from the ground track: speeding up
    along the track takes ``a_t = u cos(delta)`` and a lift component ``u sin(delta)`` across
    ``v_a``, so ``tan(phi) = u sin(delta) / g`` (right wing down when ``v_a`` points left of the
    track and the aircraft speeds up). The old frame flies wings level and drifts sideways."""
    u = np.array([u_along_mps2, 0.0, 0.0])
    v_air = V_EAST - np.array([0.0, crosswind_mps, 0.0])
    delta = math.atan2(v_air[1], v_air[0])  # v_a's azimuth from the track, left positive
    a_t, n, phi = invert(u, v_air)
    assert a_t == pytest.approx(u_along_mps2 * math.cos(delta), abs=1e-12)
    assert math.tan(phi) == pytest.approx(u_along_mps2 * math.sin(delta) / G_MPS2, abs=1e-12)
    assert n == pytest.approx(math.hypot(u_along_mps2 * math.sin(delta), G_MPS2) / G_MPS2)
    np.testing.assert_allclose(forward(a_t, n, phi, v_air), u, atol=1e-12)
    old = invert(u, V_EAST)
    assert old == pytest.approx((u_along_mps2, 1.0, 0.0), abs=1e-12)
    drift = forward(*old, v_air) - u  # the old frame's error: thrust along v_a, not the track
    assert abs(drift[1]) == pytest.approx(abs(u_along_mps2 * math.sin(delta)), rel=1e-9)
    assert abs(drift[1]) > 0.05


@pytest.mark.parametrize("wind", [(0.0, -10.0, 0.0), (0.0, 15.0, 0.0), (-6.0, -12.0, 0.0)])
@pytest.mark.parametrize("turn", [(0.0, 2.0, 0.0), (0.0, -3.5, 0.0), (1.0, 2.5, 0.0)])
def test_crosswind_turn_bank_is_the_point_mass_formula_in_wind_axes(wind, turn):
    """Level turn in a steady crosswind: ``tan(phi) = a_lateral / g`` with ``a_lateral`` the
    horizontal component of ``u`` normal to ``v_a`` (to the right positive), ``a_t`` its
    component along ``v_a``, ``n = sqrt(g^2 + a_lateral^2) / g``."""
    u = np.array(turn)
    v_air = air_velocity(V_EAST, wind)
    along, left = horizontal_axes(np.array(v_air))
    a_lateral_right = -(u @ left)
    a_t, n, phi = invert(u, np.array(v_air))
    assert math.tan(phi) == pytest.approx(a_lateral_right / G_MPS2, abs=1e-12)
    assert a_t == pytest.approx(u @ along, abs=1e-12)
    assert n == pytest.approx(math.hypot(G_MPS2, a_lateral_right) / G_MPS2, abs=1e-12)
    _, _, phi_old = invert(u, V_EAST)  # the old frame takes the component normal to the track
    assert math.tan(phi_old) == pytest.approx(-u[1] / G_MPS2, abs=1e-12)
    assert abs(math.degrees(phi - phi_old)) > 0.1


def test_inversion_then_forward_is_the_identity_in_wind_axes():
    rng = np.random.default_rng(19)
    u = rng.normal(scale=4.0, size=(300, 3))
    v = rng.normal(scale=6.0, size=(300, 3)) + np.array([40.0, -15.0, 0.0])
    w = rng.normal(scale=[8.0, 8.0, 3.0], size=(300, 3))
    v_air = v - w
    back = np.array([forward(*invert(u[i], v_air[i]), v_air[i]) for i in range(300)])
    np.testing.assert_allclose(back, u, atol=1e-9)
    # The batched inversion of the point mass takes the same frame.
    a_t, n, phi = invert_batched(u, v_air, (0.0, 0.0, -G_MPS2))
    scalar = np.array([invert(u[i], v_air[i]) for i in range(300)])
    np.testing.assert_allclose(np.stack([a_t, n, phi], -1), scalar, atol=1e-12)
    np.testing.assert_allclose(
        forward_batched(a_t, n, phi, v_air, (0.0, 0.0, -G_MPS2)), u, atol=1e-9
    )
    # The inertial frame is not the identity once the forces act in the wind axes.
    old = np.array([forward(*invert(u[i], v[i]), v_air[i]) for i in range(300)])
    assert np.abs(old - u).max() > 1.0


# ---------------------------------------------------------------- JSBSim
def test_adapter_reads_jsbsims_airspeed_vector_in_a_steady_wind():
    ac = trimmed()
    ac.write_controls(**ac.trim_controls)
    ac.set_steady_wind((3.0, -10.0, 1.0))
    ac.run(30)
    s = ac.read()
    np.testing.assert_allclose(s.wind_enu_mps, (3.0, -10.0, 1.0), atol=1e-9)
    np.testing.assert_allclose(s.v_air_enu_mps, np.subtract(s.v_enu_mps, s.wind_enu_mps))
    assert np.linalg.norm(s.v_air_enu_mps) == pytest.approx(s.airspeed_mps, abs=1e-9)
    # Not the ground speed: the wind changed the airspeed, and the nose is off v_a (sideslip).
    assert abs(s.airspeed_mps - np.linalg.norm(s.v_enu_mps)) > 1.0
    assert abs(s.beta_rad) > math.radians(5.0)
    ac.close()


def test_inner_loop_system_computes_the_python_loops_in_wind_gust_and_turbulence():
    # As tests/test_aircraft.py in calm air: integration suspended, the system runs once on the
    # state Python read. The gust moves on even in a suspended frame: the system's air-data
    # channel gives it the wind of the frame Python read, so both see the same v_a.
    c = load_aircraft("c172p")
    ac = trimmed()
    ac.engage_inner_loops(system_parameters(c, ac.trim_controls, DT_S, ac.gravity, ac.mass_kg))
    reference = InnerLoops(c, ac.trim_controls, DT_S, ac.gravity, ac.mass_kg)
    ac.set_steady_wind((4.0, -9.0, 0.5))
    ac.set_turbulence("milspec", 3, 10.0)
    ac.arm_gust(np.array([6.0, 8.0, -3.0]), 3.0)
    ac.start_gust()
    rng = np.random.default_rng(5)
    names = ("aileron", "elevator", "rudder", "throttle")
    worst, clipped, gust_seen = 0.0, [], []
    for k in range(240):
        u = rng.normal(0.0, 3.0 if k % 2 else 0.2, 3)
        s = ac.read()
        gust_seen.append(np.linalg.norm(np.subtract(s.wind_enu_mps, (4.0, -9.0, 0.5))))
        expected = reference.step(u, s)
        ac.fdm.suspend_integration()
        ac.command(*u)
        ac.fdm.run()
        got = [ac.fdm[PROPERTIES[name]] for name in names]
        was_clipped, clip = ac.loop_report()[3:5]
        ac.fdm.resume_integration()
        worst = max(worst, *(abs(a - b) for a, b in zip(got, expected, strict=True)))
        worst = max(worst, abs(clip - reference.clip_mps2))
        assert bool(was_clipped) == reference.clipped
        clipped.append(reference.clipped)
        ac.write_controls(*expected)
        ac.run(2)
    ac.close()
    assert worst < 1e-12
    assert max(gust_seen) > 5.0  # the comparison ran through the gust and the turbulence
    assert 0.1 < np.mean(clipped) < 0.9


def fly_in_wind(frame: str, wind, u_mps2, settle_s: float, command_s: float) -> dict:
    """Trim in calm air, put a steady wind on, hold ``u = 0`` for ``settle_s``, then ``u``.

    ``frame``: ``wind`` flies the JSBSim inner-loop system (true wind axes); ``inertial`` the
    Python reference loops fed the inertial velocity as their air velocity (the old frame).
    Returns the inertial velocity and bank, sampled every control period, and the times.
    """
    c = load_aircraft("c172p")
    ac = trimmed()
    if frame == "wind":
        ac.engage_inner_loops(system_parameters(c, ac.trim_controls, DT_S, ac.gravity, ac.mass_kg))
    loops = InnerLoops(c, ac.trim_controls, DT_S, ac.gravity, ac.mass_kg)
    ac.set_steady_wind(wind)
    t, v, phi = [], [], []
    for k in range(round((settle_s + command_s) / DT_S)):
        s = ac.read()
        t.append(k * DT_S)
        v.append(s.v_enu_mps)
        phi.append(s.phi_rad)
        u = u_mps2 if k * DT_S >= settle_s else (0.0, 0.0, 0.0)
        if frame == "wind":
            ac.command(*u)
        else:
            ac.write_controls(*loops.step(u, dataclasses.replace(s, v_air_enu_mps=s.v_enu_mps)))
        ac.run(2)
    ac.close()
    return {"t_s": np.array(t), "v_enu_mps": np.array(v), "phi_rad": np.array(phi)}


def test_jsbsim_holding_u_zero_in_a_steady_crosswind_keeps_its_wings_level():
    """The crosswind comes on as a step: the sideslip it makes rolls the airframe for a few
    seconds (dihedral effect; the same in both frames, since u = 0 inverts to wings level in
    any frame in a horizontal wind), after which the wind-axes loops fly wings level, crabbed,
    on the same ground track (the airspeed step's phugoid moves the speed and climb a little;
    u = 0 holds no velocity, the formation controller does)."""
    run = fly_in_wind("wind", CROSSWIND, (0.0, 0.0, 0.0), 20.0, 0.0)
    late = run["t_s"] > 15.0
    assert np.degrees(np.abs(run["phi_rad"][late])).max() < 0.5
    v = run["v_enu_mps"]
    track_deg = np.degrees(np.arctan2(v[:, 1], v[:, 0]))
    assert np.abs(track_deg[late]).max() < 0.3  # the air is 12.5 deg off the track; it holds
    assert np.degrees(np.abs(run["phi_rad"])).max() > 2.0  # the wind's step did roll it


def test_jsbsim_speed_change_in_a_crosswind_stays_on_the_ground_track():
    """0.8 m/s^2 along the ground track for 5 s in a 10 m/s crosswind: the wind-axes loops bank
    against the thrust's sideways part and stay on the track; the old inertial frame flies
    wings level and drifts sideways (``u sin(delta) = 0.17 m/s^2``, less the slow lift integral)."""
    u = (0.8, 0.0, 0.0)
    new = fly_in_wind("wind", CROSSWIND, u, 15.0, 5.0)
    old = fly_in_wind("inertial", CROSSWIND, u, 15.0, 5.0)
    on = new["t_s"] >= 15.0
    sideways_new = new["v_enu_mps"][-1, 1] - new["v_enu_mps"][on][0, 1]
    sideways_old = old["v_enu_mps"][-1, 1] - old["v_enu_mps"][on][0, 1]
    assert abs(sideways_new) < 0.35, sideways_new
    assert sideways_old > 0.6, sideways_old  # v_a points left of the track (north): drift north
    assert new["v_enu_mps"][-1, 0] - new["v_enu_mps"][on][0, 0] > 2.5  # it did speed up
    assert math.degrees(new["phi_rad"][-1]) > 0.4  # right wing down, against the thrust


# ---------------------------------------------------------------- the point mass
def test_point_mass_speed_change_in_a_crosswind_stays_on_the_ground_track():
    """The point mass's command path in the same wind axes as its forces: at the flat top of a
    slow 10 m/s crosswind gust, 0.8 m/s^2 along the track for 5 s keeps the track (with the
    inertial frame it drifted 0.6 m/s sideways)."""
    c = load_aircraft("c172p")
    v, h = c.trim.speed_mps, c.trim.altitude_m
    gust = GustSetup((0.0, -10.0, 0.0), 0.0, 120.0, False)  # peak at 60 s, |w'| < 0.04 there
    plant = PointMassPlant(
        c, np.array([0.0, 0.0, h, v, 0.0, 0.0]), np.array([[0.0, -100.0, h, v, 0.0, 0.0]]),
        DT_S, 1, gust,
    )  # fmt: skip
    u = np.zeros((1, 1, 3))
    for _ in range(round(55.0 / DT_S)):
        plant.advance(u)
    before = plant.measure()[0][0, 0, 3:].copy()
    u[..., 0] = 0.8
    for _ in range(round(5.0 / DT_S)):
        plant.advance(u)
    dv = plant.measure()[0][0, 0, 3:] - before
    assert plant.failures() == [None]
    assert abs(dv[1]) < 0.2, dv
    assert dv[0] > 2.5
    assert math.degrees(plant.extras()["bank_rad"][-1, 1]) > 0.5  # banked against the thrust
