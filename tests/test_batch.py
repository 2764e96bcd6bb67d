"""Search points flown as one batch, and the multi-fidelity (guided) search.

A batch of runs that differ in their delay, gust and initial positions must give each run
what it gives alone; the guided search must report the unguided search's brackets.
"""

import numpy as np
import pytest
from wingman.validation.loop.batch import check_batch
from wingman.validation.loop.scenario import load_scenario
from wingman.validation.loop.simulate import simulate, simulate_batch
from wingman.validation.studies.margins import (
    Axis,
    Guided,
    Search,
    axis_overrides,
    run_point,
    run_points,
)

BASE = "small-signal"


def _points() -> list[dict]:
    """Points of four axes: delays, small errors, gusts of both kinds, none and a strong one."""
    s = load_scenario(BASE)
    return [
        axis_overrides(Axis("delay", None, 0, 2, 0.1), 0.3, s),
        axis_overrides(Axis("delay", None, 0, 2, 0.1), 1.9, s),  # past the margin: it grows
        axis_overrides(Axis("stability", None, 0, 2, 0.1), 0.8, s),
        axis_overrides(Axis("gust", "tail", 0, 30, 0.5), 0.0, s),
        axis_overrides(Axis("gust", "up", 0, 30, 0.5), 20.0, s),
        axis_overrides(Axis("initial-error", None, 0, 4, 0.05), 2.5, s),
    ]


def _same_verdicts(one: list[dict], many: list[dict]) -> None:
    rows = []
    for i, (a, b) in enumerate(zip(one, many, strict=True)):
        for key in sorted(set(a) | set(b)):
            x, y = a.get(key), b.get(key)
            same = x == y or (
                isinstance(x, float) and isinstance(y, float) and x == pytest.approx(y, rel=1e-9)
            )
            if not same:
                rows.append(f"point {i} {key}: alone {x!r}, in the batch {y!r}")
    assert not rows, "verdicts differ:\n" + "\n".join(rows)


def test_ideal_points_in_one_batch_fly_as_alone():
    runs = [load_scenario(BASE, ov) for ov in _points()]
    alone = [simulate(s)[0] for s in runs]
    together = simulate_batch(runs)
    for a, b in zip(alone, together, strict=True):
        assert a.x.shape == b.x.shape
        np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(b.x0, a.x0, rtol=0, atol=1e-9)
        assert b.verdict.as_dict() == a.verdict.as_dict()
    assert {a.verdict.stability for a in alone} >= {"converging", "growing"}


def test_point_mass_points_in_one_batch_read_as_alone():
    points = _points()[2:5]  # small errors, no gust and a strong updraft
    alone = [run_point(BASE, ov, "pointmass:c172p", None) for ov in points]
    _same_verdicts(alone, run_points(BASE, points, "pointmass:c172p"))
    assert all("late_saturation_fraction" in v for v in alone)
    assert any(v["saturation_fraction"] > 0 for v in alone)  # the clipped log is per run


def test_a_batch_refuses_runs_that_differ_elsewhere():
    runs = [load_scenario(BASE), load_scenario(BASE, {"controller.coupling_gain": 0.77})]
    with pytest.raises(ValueError, match=r"controller\.coupling_gain"):
        check_batch(runs)
    with pytest.raises(ValueError, match="flies one run at a time"):
        run_points(BASE, _points()[:2], "c172p")


def _verdict(held: bool) -> list[dict]:
    return [
        {
            "verdict": "converging" if held else "growing",
            "residual_max_m": 0.01 if held else 9.0,
            "tolerance_m": 1.0,
        }
    ]


def _drive(search: Search, held_on: dict) -> tuple[dict, dict]:
    """Run a search to its end on synthetic plants; the row and the runs per plant."""
    runs: dict[str, int] = {}
    while not search.done:
        todo, plant = search.ask(), search.flying
        for x in todo:
            runs[plant] = runs.get(plant, 0) + 1
            search.tell(x, _verdict(held_on[plant](x)))
    return search.result(), runs


AXIS = Axis("gust", "tail", 0.0, 30.0, 0.5)
SAME_KEYS = ("critical", "held_up_to", "bracket", "monotone", "held_set_text", "by_tolerance")


@pytest.mark.parametrize(
    ("jsbsim_below", "point_mass_below", "widened"),
    [
        (12.3, 12.9, False),  # the point mass's crossing in the same scan cell: confirmed
        (12.3, 16.0, True),  # the next cell: widened by one scan point
        (12.3, 21.0, True),  # two cells away: widened along the scan until they agree
        (None, None, False),  # held everywhere on both: the two ends only
        (None, 5.0, True),
    ],
)
def test_the_guided_search_reports_the_unguided_searchs_brackets(
    jsbsim_below, point_mass_below, widened
):
    def held_below(limit):
        return lambda x: limit is None or x < limit

    plants = {"c172p": held_below(jsbsim_below), "pointmass:c172p": held_below(point_mass_below)}
    plain, plain_runs = _drive(Search(AXIS, "c172p", None), plants)
    locator = Search(AXIS, "pointmass:c172p", None, scan=True)
    guided, runs = _drive(Guided(AXIS, "c172p", None, "held", locator), plants)
    assert {k: guided[k] for k in SAME_KEYS} == {k: plain[k] for k in SAME_KEYS}
    assert guided["widened"] is widened and bool(guided["disagreements"]) is widened
    assert runs["pointmass:c172p"] == 9 and guided["locator"]["runs"] == 9
    assert guided["runs"] == runs["c172p"] <= plain_runs["c172p"] == plain["runs"]
    if not widened:  # the scan cells without a change were not flown on JSBSim
        assert runs["c172p"] < plain["runs"]
    if jsbsim_below is None and not widened:
        assert runs["c172p"] == 2


@pytest.mark.parametrize("cycle_up_to", [None, 18.0])
def test_a_limit_cycle_the_point_mass_lacks_corrects_its_readings(cycle_up_to):
    """JSBSim holds a 1.75 m cycle at every point (above 18 m/s a 2.6 m one); the point mass
    converges to 0.05 m: the low end's 1.7 m raise its residuals, so JSBSim flies the ends
    (and, with the larger cycle, the widening it needs), with the unguided search's rows."""

    def jsbsim(x):
        big = cycle_up_to is not None and x > cycle_up_to
        return [{"verdict": "flat", "residual_max_m": 2.6 if big else 1.75, "tolerance_m": 1.1}]

    def point_mass(x):
        return [{"verdict": "converging", "residual_max_m": 0.05, "tolerance_m": 1.1}]

    def drive(search):
        runs = 0
        while not search.done:
            todo, plant = search.ask(), search.flying
            for x in todo:
                runs += plant == "c172x"
                search.tell(x, (jsbsim if plant == "c172x" else point_mass)(x))
        return search.result(), runs

    plain, plain_runs = drive(Search(AXIS, "c172x", None))
    locator = Search(AXIS, "pointmass:c172x", None, scan=True)
    guided, runs = drive(Guided(AXIS, "c172x", None, "held", locator))
    assert {k: guided[k] for k in SAME_KEYS} == {k: plain[k] for k in SAME_KEYS}
    assert guided["locator"]["residual_offset_m"] == pytest.approx(1.7)
    assert plain_runs == 9  # nothing changes along the scan: no bisection
    if cycle_up_to is None:
        assert runs == 2 and not guided["widened"]
    else:  # held at 2.2 m up to 18, not above: the corrected locator misses it, JSBSim widens
        assert guided["widened"] and runs <= plain_runs
