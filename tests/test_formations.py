"""Generated formations (shape, size, graph) and mixed fleets."""

import numpy as np
import pytest
from wingman.validation.cli import main
from wingman.validation.loop.formations import GRAPHS, SHAPES
from wingman.validation.loop.parts import plant_parts
from wingman.validation.loop.scenario import ScenarioError, load_scenario
from wingman.validation.loop.simulate import simulate


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("graph", GRAPHS)
def test_every_shape_and_graph_makes_a_formation_that_holds(shape, graph):
    s = load_scenario(
        "small-signal",
        {
            "formation.shape": shape,
            "formation.count": 9,
            "formation.spacing_m": 40.0,
            "topology.graph": graph,
            "simulation.horizon_s": 40.0,
        },
    )
    f = np.array(s.formation.offsets_m)
    spots = np.vstack([np.zeros(3), f])  # the leader too
    gaps = np.linalg.norm(spots[:, None] - spots[None], axis=-1) + np.eye(10) * 1e9
    assert s.n_followers == 9 and gaps.min() >= 40.0 - 1e-9
    assert not s.build_topology().unreachable_followers()
    assert simulate(s)[0].verdict.held


def test_a_vee_of_four_is_the_expected_geometry():
    # leader flying east: the vee opens behind it, one spacing back and out per rank
    s = load_scenario(
        "paper",
        {
            "formation.shape": "vee",
            "formation.count": 4,
            "formation.spacing_m": 50.0,
            "formation.initial_error_m": 0.0,
        },
    )
    assert np.allclose(
        s.formation.offsets_m, [[-50, -50, 0], [-50, 50, 0], [-100, -100, 0], [-100, 100, 0]]
    )
    assert np.allclose(
        np.array(s.formation.initial_position_m) - s.leader.position_m, s.formation.offsets_m
    )


def test_a_chain_is_as_many_hops_deep_as_followers():
    s = load_scenario(
        "paper", {"formation.shape": "echelon", "formation.count": 6, "topology.graph": "chain"}
    )
    assert sorted(s.build_topology().hops().tolist()) == [1, 2, 3, 4, 5, 6]


@pytest.mark.parametrize(
    "key, value, needle",
    [
        ("formation.shape", "circle", "formation.shape"),
        ("formation.count", 0, "formation.count"),
        ("topology.graph", "star", "topology.graph"),
        ("formation.spacing_m", -5, "spacing"),
    ],
)
def test_bad_generator_values_are_refused(key, value, needle):
    with pytest.raises(ScenarioError, match=needle):
        load_scenario("paper", {"formation.shape": "vee", key: value})


def test_the_generator_works_from_set_and_monte_carlo(tmp_path, capsys):
    assert (
        main(
            [
                "ideal",
                "small-signal",
                "--set",
                'formation.shape="grid"',
                "--set",
                "formation.count=16",
                "--json",
            ]
        )
        == 0
    )
    assert '"status": "ok"' in capsys.readouterr().out
    spec = tmp_path / "scale.toml"
    spec.write_text(
        'base = "small-signal"\nplants = ["ideal"]\nn = 2\n[set]\n'
        '"formation.shape" = "vee"\n"simulation.horizon_s" = 5.0\n'
        '[[vary]]\nkey = "formation.count"\ndist = "choice"\nvalues = [4, 12]\n'
    )
    assert main(["montecarlo", str(spec), "--workers", "1", "--out", str(tmp_path / "o")]) == 0


def test_a_mixed_fleet_flies_each_airframe_and_refuses_one_that_cannot_keep_up():
    from wingman.validation.loop.flight import adapt_to_aircraft, fleet, jsbsim_factory
    from wingman.validation.loop.scenario import load_aircraft

    s = load_scenario("mixed-fleet", {"simulation.horizon_s": 2.0, "criterion.cap_s": 2.0})
    c172p = load_aircraft("c172p")
    adapted = adapt_to_aircraft(s, c172p)
    plant = jsbsim_factory(adapted, c172p)(plant_parts(adapted))
    try:
        assert [c.name for c in plant.configs] == ["c172p", "c172x", "c172p", "c172x", "c172p"]
        assert [a.model for a in plant.aircraft] == [c.model for c in plant.configs]
    finally:
        plant.close()
    slow = load_scenario(
        "mixed-fleet", {"formation.aircraft": ["c172p", "J3Cub", "c172p", "c172p", "c172p"]}
    )
    with pytest.raises(ScenarioError, match=r"UAV1 \(J3Cub\) cannot fly the leader's"):
        fleet(slow, c172p)
