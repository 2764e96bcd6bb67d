"""Separation, wake and chain metrics against hand-computed cases."""

import numpy as np
import pytest
from wingman.controllers.topology import Topology
from wingman.validation.loop import metrics
from wingman.validation.loop.scenario import SafetySpec, load_scenario
from wingman.validation.loop.simulate import simulate


def test_minimum_separation_of_two_crossing_aircraft():
    # the leader flies east at 10 m/s from the origin; UAV1 flies west at 10 m/s from
    # (100, 5, 0): the distance sqrt((100 - 20 t)^2 + 25) is smallest, 5 m, at t = 5 s
    t = np.arange(0.0, 10.0 + 1e-9, 0.01)
    lead = np.stack([10 * t, 0 * t, 0 * t], axis=-1)
    other = np.stack([100 - 10 * t, 5 + 0 * t, 0 * t], axis=-1)
    sep = metrics.min_separation(np.stack([lead, other], axis=1), t)
    assert sep["min_separation_m"] == pytest.approx(5.0, abs=1e-9)
    assert sep["pair"] == ["UAV0", "UAV1"] and sep["time_s"] == pytest.approx(5.0)


@pytest.mark.parametrize(
    "offset, expected_s",
    [
        ((-50.0, 0.0, 0.0), 10.0),
        ((-50.0, 20.0, 0.0), 0.0),
        ((-50.0, 0.0, -20.0), 0.0),
        ((50.0, 0.0, 0.0), 10.0),
    ],
)
def test_time_in_a_wake_zone(offset, expected_s):
    # 10 s of flight east at 40 m/s, the other aircraft at a fixed offset; span 11 m, zone
    # 20 spans back, 1 span to the side, 1 below and 0.5 above. The last case puts UAV0 in
    # UAV1's wake instead.
    dt = 0.1
    t = np.arange(0, 100) * dt
    lead = np.stack([40 * t, 0 * t, 0 * t], axis=-1)
    pos = np.stack([lead, lead + np.array(offset)], axis=1)
    vel = np.broadcast_to(np.array([40.0, 0, 0]), pos.shape)
    w = metrics.wake_time_s(pos, vel, dt, 11.0, 20.0, 1.0, 1.0, 0.5)
    assert w["total_s"] == pytest.approx(expected_s)


def test_hops_follow_the_links_from_the_leader():
    # leader -> UAV1 -> UAV2 -> UAV3, and UAV4 pinned
    adj = np.zeros((5, 5))
    adj[2, 1] = adj[3, 2] = 1
    topo = Topology(adj, np.array([1.0, 0, 0, 1.0]))
    assert topo.hops().tolist() == [1, 2, 3, 1]


def test_the_paper_formation_flies_two_aircraft_in_trail():
    # Table 2: UAV3 flies 105 m straight behind the leader, UAV4 74.3 m behind UAV3
    s = load_scenario("paper")
    run = simulate(s)[0]
    safe = metrics.safety(run, s.build_topology().hops(), SafetySpec())
    wake = safe["wake"]["per_aircraft"]
    assert wake["UAV3"] > 40 and wake["UAV4"] > 40 and wake["UAV1"] == 0 == wake["UAV2"]
    sep = safe["min_separation"]
    assert sep["pair"] == ["UAV3", "UAV4"] and 15 < sep["min_separation_m"] < 25
