"""Leader manoeuvres: the reference path, the door, the observer's model and a flown turn."""

import math

import numpy as np
import pytest
from wingman.controllers.model import envelope_profile, leader_reference, leader_state
from wingman.validation.cli import main
from wingman.validation.loop.flight import check_manoeuvres, fly
from wingman.validation.loop.scenario import ScenarioError, load_aircraft, load_scenario
from wingman.validation.loop.simulate import simulate

X0 = np.array([0.0, 0.0, 3000.0, 50.0, 0.0, 0.0])
DT = 1 / 60


def test_without_manoeuvres_the_reference_is_the_constant_velocity_leader_bit_for_bit():
    ref = leader_reference(X0, DT, 600)
    assert np.array_equal(ref.states, leader_state(X0, np.arange(601) * DT))
    assert not ref.accel_mps2.any()


def test_a_standard_rate_turn_turns_180_deg_at_constant_speed():
    # 3 deg/s, 2 s ramps: the heading turns 3 * (62 - 2) = 180 deg
    ref = leader_reference(X0, DT, 80 * 60, (("turn", 10.0, 62.0, 3.0, 2.0),))
    v_end = ref.state(75 * 60)[3:]
    assert v_end == pytest.approx([-50.0, 0.0, 0.0], abs=1e-6)
    speeds = np.linalg.norm(ref.states[:, 3:], axis=1)
    assert speeds == pytest.approx(50.0, abs=1e-9)
    steady = ref.accel_mps2[20 * 60 : 60 * 60]  # V omega, to the left of the track
    assert np.linalg.norm(steady, axis=1) == pytest.approx(50 * math.radians(3.0), rel=1e-9)
    v = ref.states[20 * 60 : 60 * 60, 3:]
    assert (np.cross(v, steady)[:, 2] > 0).all()
    # the path is a half circle of radius V / omega: 2 R north of where it started turning
    radius = 50 / math.radians(3.0)
    moved = ref.state(75 * 60)[:3] - ref.state(10 * 60)[:3]
    assert moved[1] == pytest.approx(2 * radius, rel=2e-3)


def test_climb_and_speed_change_reach_their_targets():
    climb = leader_reference(X0, DT, 60 * 60, (("climb", 10.0, 30.0, 2.5, 2.0),))
    assert climb.state(50 * 60)[2] - 3000.0 - 50 * 0 == pytest.approx(2.5 * 28.0, rel=1e-6)
    assert climb.state(25 * 60)[5] == pytest.approx(2.5)
    speed = leader_reference(X0, DT, 60 * 60, (("speed", 10.0, 20.0, 5.0, 2.0),))
    assert speed.state(40 * 60)[3] == pytest.approx(55.0, abs=1e-9)
    t = np.arange(0, 60 * 60 + 1) * DT
    s, ds = envelope_profile(t, 10.0, 20.0, 2.0)
    assert s.max() == 1.0 and s[0] == 0.0 and s[-1] == 0.0
    assert np.gradient(s, DT) == pytest.approx(ds, abs=0.01)


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"leader.manoeuvres": [{"kind": "turn", "start_s": 1, "duration_s": 3}]}, "ramp_s"),
        (
            {
                "leader.manoeuvres": [
                    {"kind": "turn", "start_s": 1, "duration_s": 9, "climb_rate_mps": 2}
                ]
            },
            "is for kind = 'climb'",
        ),
        (
            {
                "leader.manoeuvres": [
                    {"kind": "speed", "start_s": 1, "duration_s": 9, "speed_change_mps": -30},
                    {"kind": "speed", "start_s": 20, "duration_s": 9, "speed_change_mps": -30},
                ]
            },
            "below zero",
        ),
        (
            {
                "leader.manoeuvres": [
                    {"kind": "turn", "start_s": 1, "duration_s": 9, "turn_rate_deg_s": 45}
                ]
            },
            "turn_rate_deg_s must be in",
        ),
        ({"leader.manoeuvres": [{"kind": "loop", "start_s": 1, "duration_s": 9}]}, "kind"),
    ],
)
def test_bad_manoeuvres_are_refused_at_the_door(overrides, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario("turn", overrides)


@pytest.mark.parametrize(
    "manoeuvre, message",
    [
        ({"kind": "turn", "turn_rate_deg_s": 9.0}, "deg of bank, beyond the c172p"),
        ({"kind": "climb", "climb_rate_mps": 5.0}, "sustained"),
        ({"kind": "speed", "speed_change_mps": 20.0}, "speed band"),
    ],
)
def test_a_manoeuvre_the_airframe_cannot_fly_is_exit_2(manoeuvre, message, capsys):
    m = {"start_s": 10.0, "duration_s": 20.0, **manoeuvre}
    s = load_scenario("small-signal", {"leader.manoeuvres": [m]})
    with pytest.raises(ScenarioError, match=message):
        check_manoeuvres(s, load_aircraft("c172p"))
    key = next(k for k in manoeuvre if k != "kind")
    kind, value = manoeuvre["kind"], manoeuvre[key]
    text = f"{{kind = '{kind}', start_s = 10.0, duration_s = 20.0, {key} = {value}}}"
    assert main(["fly", "small-signal", "--set", f"leader.manoeuvres=[{text}]"]) == 2
    assert message in capsys.readouterr().err


def test_the_manoeuvre_model_lets_the_observers_follow_the_turn():
    errors = {}
    for model in ("constant_velocity", "manoeuvre"):
        run = simulate(load_scenario("turn", {"observer.leader_model": model}))[0]
        late = slice(40 * 60, 70 * 60)  # inside the steady turn
        errors[model] = np.abs(run.xhat[late] - run.x0[late, None]).max()
    # the constant-velocity observers lag a turning leader; told the turn, they do not
    assert errors["manoeuvre"] < 1e-3 * errors["constant_velocity"]
    assert errors["constant_velocity"] > 0.1


def test_the_turn_on_the_c172p_keeps_the_leader_and_followers_inside_their_envelope():
    config = load_aircraft("c172p")
    jsb, _ = fly(load_scenario("turn"), config)
    assert jsb.failure is None, jsb.failure
    bank_deg = np.degrees(np.abs(jsb.extras["bank_rad"]))
    assert bank_deg[:, 0].max() <= config.limits.bank_max_deg
    # the leader banks about atan(V omega / g) = 13.5 deg in the steady turn
    steady = bank_deg[30 * 60 : 60 * 60, 0]
    assert steady.mean() == pytest.approx(13.5, abs=1.5)
    cas = jsb.extras["cas_mps"]
    assert config.stall.speed_1g_cas_mps < cas.min()
    assert cas.max() < config.limits.vne_cas_mps
    # and the leader flies its half circle: heading nearly reversed at 70 s (174 deg)
    assert jsb.x0[-1, 3] < -40.0


def test_the_turn_axis_ends_at_the_airframes_bank_limit():
    from wingman.validation.studies.margins import Axis, axis_overrides, within_airframe

    axis = Axis("turn", None, 0.0, 10.0, 0.05)
    assert within_airframe(axis, "ideal") == axis
    c172p = within_airframe(axis, "c172p")
    # g tan(35 deg) / 45 m/s = 0.1526 rad/s = 8.74 deg/s
    assert c172p.hi == pytest.approx(8.74) and c172p.limit == "bank"
    s = load_scenario(
        "small-signal", axis_overrides(c172p, c172p.hi, load_scenario("small-signal"))
    )
    check_manoeuvres(s, load_aircraft("c172p"))  # flyable at the end of the range
