"""What the margin searches fly: a run shared by the points it serves, seeds only where they count.

The searches are driven on a fake pool whose tasks return synthetic verdicts, so these tests
count runs without flying them; the flown checks: a gust of zero amplitude is the same run
whatever its direction, and a seed of a stochastic claim flown alone gives its run's summary.
"""

from __future__ import annotations

import pytest
from wingman.validation.loop.scenario import load_scenario
from wingman.validation.studies.margins import (
    STOCHASTIC_SEEDS,
    Axis,
    Job,
    SearchSet,
    axis_overrides,
    gust_vector,
    run_point,
    timed,
)

BASE = "small-signal"
HELD = {"verdict": "converging", "held": True, "residual_max_m": 0.1, "tolerance_m": 1.1}
GROWING = {"verdict": "growing", "held": False, "residual_max_m": 50.0, "tolerance_m": 1.1}


class FakeTask:
    def __init__(self, args, verdict_of):
        self.args, self._verdict_of = args, verdict_of

    def result(self):
        _, ov, plant, seed = self.args
        return self._verdict_of(ov, plant, seed), 2.0  # (verdict, seconds), as timed() gives


class FakePool:
    """Records every submitted run; tasks return ``verdict_of(overrides, plant, seed)``."""

    def __init__(self, verdict_of):
        self.verdict_of, self.submitted = verdict_of, []

    def submit(self, fn, *args, stored=True):
        assert fn is timed and args[0] is run_point, "these tests fly one timed run per task"
        self.submitted.append(args[1:])
        return FakeTask(args[1:], self.verdict_of)


def _drive(searches: SearchSet, pool: FakePool) -> list[dict]:
    searches.feed(pool)
    while searches.running:
        for task in list(searches.running):
            searches.collect(task)
        searches.feed(pool)
    return searches.rows()


def verdicts_read(rows: list[dict]) -> int:
    return sum(r["runs"] for r in rows)


def test_no_gust_is_one_run_on_every_gust_axis():
    s = load_scenario(BASE)
    jobs = [Job(Axis("gust", d, 0.0, 30.0, 0.5), "c172p") for d in ("head", "left", "up")]
    pool = FakePool(lambda ov, plant, seed: HELD if ov["gust.amplitude_mps"] < 12 else GROWING)
    searches = SearchSet(BASE, s, jobs, progress=False, guided=False)
    rows = _drive(searches, pool)
    zero = [args for args in pool.submitted if args[1]["gust.amplitude_mps"] == 0]
    assert len(zero) == 1
    for row in rows:  # each row still reads the point, and finds its own crossing
        assert row["points"][0]["value"] == 0.0 and row["points"][0]["reading"]
        assert 11.5 <= row["critical"] <= 12.5
    flown = len(pool.submitted)
    assert verdicts_read(rows) == flown + 2  # the two rows that shared the run read it too
    assert searches.flown == {"jsbsim": flown} and searches.seconds == {"jsbsim": 2.0 * flown}


@pytest.mark.parametrize("plant", ["ideal", "pointmass:c172p"])
def test_a_gust_of_zero_amplitude_is_the_same_run_in_every_direction(plant):
    s = load_scenario(BASE)
    canonical = run_point(
        BASE, axis_overrides(Axis("gust", "left", 0, 30, 0.5), 0.0, s), plant, None
    )
    for direction in ("left", "down"):
        written = {"gust.amplitude_mps": 0.0, "gust.direction": gust_vector(s, direction)}
        assert run_point(BASE, written, plant, None) == canonical


def test_a_stochastic_point_flies_its_other_seeds_only_when_it_may_hold():
    s = load_scenario(BASE)
    seed0 = s.simulation.seed

    def verdict_of(ov, plant, seed):
        severity = ov["turbulence.severity"]
        if severity <= 2:
            return HELD
        if severity == 3:  # held on the first seed, lost on a later one
            return GROWING if seed == seed0 + 7 else HELD
        if severity == 4:  # a 2 m limit cycle: held at 2x and 4x the tolerance only
            return {**HELD, "verdict": "flat", "held": False, "residual_max_m": 2.0}
        return GROWING

    pool = FakePool(verdict_of)
    jobs = [Job(Axis("turbulence", None, 1, 7, 1), "c172p")]
    (row,) = _drive(SearchSet(BASE, s, jobs, progress=False, guided=False), pool)
    seeds = {p["value"]: p["seeds"] for p in row["points"]}
    assert seeds == {1: 10, 2: 10, 3: 10, 4: 10, 5: 1, 6: 1, 7: 1}
    assert STOCHASTIC_SEEDS == 10
    assert len(pool.submitted) == row["runs"] == 43
    held = {p["value"]: p["reading"] for p in row["points"]}
    assert held == {1: True, 2: True, 3: False, 4: False, 5: False, 6: False, 7: False}
    assert row["by_tolerance"]["4"]["held_set_text"] == "held on 1-2, 4; not held on 3, 5-7"
    assert {args[3] for args in pool.submitted} == set(range(seed0, seed0 + 10))


def test_a_seeds_row_is_the_seeds_run_without_its_twin():
    """``task_seeds`` flies an aircraft's seeds alone (no ideal twin, series or logs): each row
    is the summary ``task_run`` gives for that seed, but for the fidelity against the twin."""
    from wingman.validation.studies.validate import task_run, task_seeds

    (row,) = task_seeds("random-delay", "c172p", 1)["rows"]
    full = task_run("random-delay", "c172p", {"simulation.seed": 0})["summary"]
    assert row == {k: v for k, v in full.items() if k != "fidelity"}
