"""The loop's one builder: the loop and the plants receive built parts, never the scenario."""

import dataclasses

import numpy as np
from wingman.validation.loop.parts import LoopParts, PlantParts, build, plant_parts
from wingman.validation.loop.plants import IdealPlant
from wingman.validation.loop.scenario import Scenario, load_scenario
from wingman.validation.loop.simulate import simulate, simulate_batch


def _no_scenario_in(value, path: str = "parts") -> list[str]:
    """Paths inside ``value`` (dataclasses, lists, tuples, dicts) that hold a Scenario."""
    if isinstance(value, Scenario):
        return [path]
    found = []
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            found += _no_scenario_in(getattr(value, f.name), f"{path}.{f.name}")
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            found += _no_scenario_in(v, f"{path}[{i}]")
    elif isinstance(value, dict):
        for k, v in value.items():
            found += _no_scenario_in(v, f"{path}[{k!r}]")
    return found


def test_the_parts_hold_no_scenario():
    for name, overrides in [
        ("paper", {}),
        ("lossy", {}),
        ("turn", {}),
        ("paper", {"network.observer_messages": "delayed", "delay.link_extra_s": [[0.1] * 4] * 4}),
    ]:
        s = load_scenario(name, overrides)
        parts = build([s, s], [0, 1])
        assert isinstance(parts, LoopParts)
        assert _no_scenario_in(parts) == [], name


def test_a_batch_of_search_points_carries_each_runs_values():
    base = load_scenario("small-signal")
    runs = [
        load_scenario("small-signal", {"delay.tau_s": 0.3, "gust.amplitude_mps": 0.0}),
        load_scenario("small-signal", {"delay.tau_s": 0.5, "gust.amplitude_mps": 4.0}),
    ]
    parts = build(runs, [0, 0], per_run=True)
    assert parts.plant.per_run
    for r, s in enumerate(runs):
        np.testing.assert_array_equal(parts.plant.followers_x[r], s.followers_initial())
        np.testing.assert_array_equal(parts.plant.gust_peaks_mps[r], s.gust.peak_vector_mps())
        assert (parts.exchange.delays[:, r] == round(s.delay.tau_s * 60)).all()
    same = build([base, base], [0, 1])
    assert not same.plant.per_run and same.plant.followers_x.shape == (2, base.n_followers, 6)


def test_a_plant_factory_receives_plant_parts_only():
    s = load_scenario("paper")
    received = []

    def factory(p):
        received.append(p)
        return IdealPlant(p)

    mine, ideal = simulate(s, factory)[0], simulate(s)[0]
    assert [type(p) for p in received] == [PlantParts]
    np.testing.assert_array_equal(mine.x, ideal.x)
    # a plant built outside the loop from the same parts steps the same initial state
    x, x0 = IdealPlant(plant_parts(s)).measure()
    np.testing.assert_array_equal(x[0], ideal.x[0])
    np.testing.assert_array_equal(x0[0], ideal.x0[0])


def test_a_batch_flies_its_points_as_alone_through_the_builder():
    runs = [load_scenario("small-signal", {"delay.tau_s": t}) for t in (0.2, 0.6)]
    together = simulate_batch(runs)
    for s, b in zip(runs, together, strict=True):
        a = simulate(s)[0]
        np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-9)
        assert b.verdict.as_dict() == a.verdict.as_dict()
