"""How far each guarantee holds, axis by axis: measured margins (``wingman margins``).

For each axis and plant the critical value at which the formation stops being held (the one
criterion of :mod:`validation.loop.criterion`) is bracketed, then bisected to a stated
tolerance, assuming it is held below the critical value and not above it. Every run is
independent; the searches of all axes and plants advance together on one local pool or Dask
cluster (each search submits its next point as soon as its last one is judged).

Axes (value, search range, tolerance):

* ``delay``: fixed ``delay.tau_s`` on the control grid, 0 to 1.5x the exact margin, 2 steps;
* ``gust:DIR``: the amplitude of the scenario's 1-cosine gust (start and duration kept) in
  m/s, 0-30 m/s, 0.5 m/s, blowing ``head`` (against the leader's track), ``tail`` (along it),
  ``left``, ``right`` (toward that side of the track), ``up`` or ``down``;
* ``turbulence``: the MIL-spec severity index 1-7 (JSBSim; stochastic: held at a severity when
  every one of ``seeds`` seeded runs holds);
* ``initial-error``: the factor s on the scenario's initial position errors (s = 1 is the
  scenario as written), 0-4, 0.05;
* ``coupling``: the coupling gain a of Eq. 11, 0-10, 0.05;
* ``loss``: the Bernoulli loss probability per link and message (1 s timeout), 0-1, 0.02;
* ``broadcast``: the broadcast period of the followers' messages, 0-5 s, 0.1 s;
* ``count``: the number of followers of a chained vee (``formation.shape``), 1-64, 1;
* ``turn``: the rate of a sustained leader turn to the left from 10 s (deg/s), 0-10, 0.05; on an
  aircraft up to the rate its bank limit allows at trim speed, ``g tan(phi_max) / V`` (a row
  held up to there says ``limit: bank``);
* ``wind:DIR``: the speed of a steady uniform wind (``[wind]``) blowing ``head``, ``tail``,
  ``left`` or ``right`` relative to the leader's track, 0-30 m/s, 0.5 m/s, the leader holding
  its airspeed and heading (``leader.reference = "air"``: on the paper's ground reference the
  leader's airspeed moves with the wind, which the door bounds by the speed band);
* ``mass``: each aircraft's mass as a factor on its ``[loading]`` (``loading.mass_factor``),
  1-1.25, 0.01 (heavier climbs and accelerates less; beyond about 1.25 JSBSim cannot trim
  the c172p at 3000 m).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from wingman.validation.loop.criterion import describe
from wingman.validation.loop.scenario import (
    MANOEUVRE_RANGE,
    MAX_DELAY_S,
    MAX_FOLLOWERS,
    MAX_GAIN,
    MAX_GUST_MPS,
    MAX_WIND_MPS,
    Scenario,
    ScenarioError,
    load_aircraft,
    load_scenario,
)
from wingman.validation.studies.workers import runner

GUST_DIRECTIONS = ("head", "tail", "left", "right", "up", "down")
WIND_DIRECTIONS = ("head", "tail", "left", "right")
AXES = (
    "delay",
    "gust",
    "turbulence",
    "initial-error",
    "coupling",
    "loss",
    "broadcast",
    "count",
    "turn",
    "wind",
    "mass",
)
DEFAULT_RANGE = {
    "gust": (0.0, 30.0),
    "turbulence": (1.0, 7.0),
    "initial-error": (0.0, 4.0),
    "coupling": (0.0, 10.0),
    "loss": (0.0, 1.0),
    "broadcast": (0.0, 5.0),
    "count": (1.0, 64.0),
    "turn": (0.0, 10.0),
    "wind": (0.0, 30.0),
    "mass": (1.0, 1.25),
}
DEFAULT_TOLERANCE = {
    "gust": 0.5,
    "turbulence": 1.0,
    "initial-error": 0.05,
    "coupling": 0.05,
    "loss": 0.02,
    "broadcast": 0.1,
    "count": 1.0,
    "turn": 0.05,
    "wind": 0.5,
    "mass": 0.01,
}
LIMITS = {  # the physical range of each axis (units as in the scenario keys)
    "delay": (0.0, MAX_DELAY_S, "s"),
    "gust": (0.0, MAX_GUST_MPS, "m/s"),
    "turbulence": (1.0, 7.0, "(MIL-spec severity)"),
    "initial-error": (0.0, 100.0, "x Table 3"),
    "coupling": (0.0, MAX_GAIN, ""),
    "loss": (0.0, 1.0, "(probability)"),
    "broadcast": (0.0, MAX_DELAY_S, "s"),
    "count": (1.0, float(MAX_FOLLOWERS), "followers"),
    "turn": (0.0, MANOEUVRE_RANGE["turn"], "deg/s"),
    "wind": (0.0, MAX_WIND_MPS, "m/s"),
    "mass": (0.5, 1.5, "x [loading]"),
}
DELAY_SEARCH_FACTOR = 1.5  # the delay search goes up to this x the exact margin
DELAY_TOLERANCE_STEPS = 2
STOCHASTIC = ("turbulence",)


@dataclass(frozen=True)
class Axis:
    """One searched axis: its name, the gust direction if any, range and tolerance."""

    name: str
    direction: str | None
    lo: float
    hi: float
    tolerance: float
    limit: str | None = None  # what ends the range, when not the axis itself (``bank``)

    @property
    def label(self) -> str:
        """``gust:tail`` style label."""
        return f"{self.name}:{self.direction}" if self.direction else self.name

    @property
    def integer(self) -> bool:
        """Whether the axis takes integer values (turbulence severity, formation size)."""
        return self.name in ("turbulence", "count")


def parse_axes(texts: list[str], scenario: Scenario, exact_margin_s: float) -> list[Axis]:
    """Axes from ``--axis`` values (``delay``, ``gust``, ``gust:tail``, ``wind:left``, ...).

    ``gust`` alone means all six gust directions, ``wind`` all four wind directions.

    ``AXIS=LO:HI`` and ``AXIS=LO:HI:TOL`` set the range and tolerance.

    Raises
    ------
    ScenarioError
        On an unknown axis or direction, a range with lo >= hi or outside :data:`LIMITS`, a
        tolerance <= 0 or larger than the range.
    """
    out = []
    for text in texts or list(AXES):
        name, _, rest = text.partition("=")
        name, _, direction = name.partition(":")
        if name not in AXES:
            raise ScenarioError(f"--axis {text}: unknown axis {name!r} (one of {', '.join(AXES)})")
        directions = {"gust": GUST_DIRECTIONS, "wind": WIND_DIRECTIONS}.get(name, ())
        if direction and direction not in directions:
            raise ScenarioError(
                f"--axis {text}: unknown direction {direction!r}"
                + (f" ({name} takes {', '.join(directions)})" if directions else "")
            )
        rate = scenario.simulation.rate_hz
        if name == "delay":
            hi = math.ceil(DELAY_SEARCH_FACTOR * max(exact_margin_s, 1.0) * rate) / rate
            lo, tol = 0.0, DELAY_TOLERANCE_STEPS / rate
        else:
            (lo, hi), tol = DEFAULT_RANGE[name], DEFAULT_TOLERANCE[name]
        if rest:
            try:
                parts = [float(v) for v in rest.split(":")]
            except ValueError:
                parts = []
            if len(parts) not in (2, 3) or not all(map(math.isfinite, parts)):
                raise ScenarioError(f"--axis {text}: expected AXIS=LO:HI or AXIS=LO:HI:TOL")
            lo, hi = parts[:2]
            tol = parts[2] if len(parts) == 3 else tol
        if not lo < hi:
            raise ScenarioError(f"--axis {text}: the range needs lo < hi, got {lo} and {hi}")
        if not 0 < tol <= hi - lo:
            raise ScenarioError(
                f"--axis {text}: the tolerance must be in (0, {hi - lo:g}] (the range), got {tol}"
            )
        low, high, unit = LIMITS[name]
        if not (low <= lo and hi <= high):
            raise ScenarioError(
                f"--axis {text}: the {name} range lies in [{low:g}, {high:g}] {unit}"
            )
        for d in directions if directions and not direction else (direction or None,):
            out.append(Axis(name, d, lo, hi, tol))
    return out


def applies(axis: Axis, plant: str) -> bool:
    """Whether an axis can be searched on a plant (turbulence and mass need an aircraft)."""
    return not (axis.name in ("turbulence", "mass") and plant == "ideal")


def within_airframe(axis: Axis, plant: str) -> Axis:
    """The turn axis on an aircraft ends at the rate its bank limit allows at trim speed."""
    if axis.name != "turn" or plant == "ideal":
        return axis
    from wingman.validation.loop.flight import parse_plant

    config = load_aircraft(parse_plant(plant)[1])
    g_mps2 = 9.80665
    bank_rad = math.radians(config.limits.bank_max_deg)
    limit = (
        math.floor(math.degrees(g_mps2 * math.tan(bank_rad) / config.trim.speed_mps) * 100) / 100
    )
    if limit >= axis.hi:
        return axis
    tol = min(axis.tolerance, limit - axis.lo)
    return Axis(axis.name, axis.direction, axis.lo, limit, tol, "bank")


def gust_vector(scenario: Scenario, direction: str) -> list[float]:
    """Unit wind direction (ENU) for a direction relative to the leader's horizontal track."""
    v = np.array(scenario.leader.velocity_mps, float)
    track = v[:2] / np.linalg.norm(v[:2]) if np.linalg.norm(v[:2]) > 0 else np.array([1.0, 0])
    left = np.array([-track[1], track[0]])
    vec = {
        "head": [*(-track), 0.0],
        "tail": [*track, 0.0],
        "left": [*left, 0.0],
        "right": [*(-left), 0.0],
        "up": [0.0, 0.0, 1.0],
        "down": [0.0, 0.0, -1.0],
    }[direction]
    return [float(c) for c in vec]


def axis_overrides(axis: Axis, value: float, scenario: Scenario) -> dict[str, Any]:
    """The scenario overrides that put the axis at ``value``."""
    if axis.name == "delay":
        return {"delay.kind": "fixed", "delay.tau_s": value}
    if axis.name == "gust":
        return {
            "gust.amplitude_mps": value,
            "gust.direction": gust_vector(scenario, axis.direction),
        }
    if axis.name == "turbulence":
        return {"turbulence.kind": "milspec", "turbulence.severity": round(value)}
    if axis.name == "wind":  # meteorological: the direction it blows from
        v = np.array(scenario.leader.velocity_mps, float)
        track_deg = math.degrees(math.atan2(v[0], v[1]))  # from north, clockwise
        offset = {"head": 0.0, "tail": 180.0, "left": 90.0, "right": -90.0}[axis.direction]
        return {
            "wind.speed_mps": value,
            "wind.from_deg": (track_deg + offset) % 360.0,
            "wind.profile": "uniform",
            "leader.reference": "air",
        }
    if axis.name == "mass":
        return {"loading.mass_factor": value}
    if axis.name == "coupling":
        return {"controller.coupling_gain": value}
    if axis.name == "loss":  # Bernoulli per link, neighbours dropped after 1 s of silence
        return {
            "network.loss": "bernoulli",
            "network.loss_probability": value,
            "network.timeout_s": 1.0,
        }
    if axis.name == "broadcast":  # on the control grid
        rate = scenario.simulation.rate_hz
        return {"network.broadcast_period_s": round(value * rate) / rate}
    if axis.name == "turn":  # sustained from 10 s to the end of the run
        turn = {"kind": "turn", "start_s": 10.0, "duration_s": 86_400.0, "turn_rate_deg_s": value}
        return {"leader.manoeuvres": [turn]}
    if axis.name == "count":  # a vee of that many followers, chained
        return {
            "formation.shape": "vee",
            "formation.count": round(value),
            "topology.graph": "chain",
        }
    desired = scenario.leader_initial()[:3] + scenario.offsets()[:, :3]
    start = np.array(scenario.formation.initial_position_m)
    return {"formation.initial_position_m": (desired + value * (start - desired)).tolist()}


def run_point(name: str, overrides: dict, plant: str, seed: int | None) -> dict[str, Any]:
    """One run at one point of an axis; returns the criterion's verdict as a dict.

    ``plant``: ``ideal``, an aircraft name or file (JSBSim), or ``pointmass:NAME``; the
    scenario is adapted to the aircraft as in ``wingman fly``.
    """
    from wingman.validation.loop.flight import fly_alone, parse_plant
    from wingman.validation.loop.simulate import simulate

    ov = dict(overrides) if seed is None else {**overrides, "simulation.seed": seed}
    s = load_scenario(name, ov)
    kind, aircraft = parse_plant(plant)
    run = simulate(s)[0] if kind == "ideal" else fly_alone(s, load_aircraft(aircraft), kind)
    return run.verdict.as_dict()


class Search:
    """Bracketing, then bisection, of the value where ``held`` turns false.

    ``ask()`` gives the points to run now, ``tell(value, held)`` takes a verdict; when
    ``done``, ``result()`` gives the row. Points on an integer axis, or on the control grid for
    the delay, are rounded to it (``step``).
    """

    def __init__(self, axis: Axis, plant: str, step: float | None) -> None:
        self.axis, self.plant, self._step = axis, plant, step
        self._known: dict[float, bool] = {}
        self._pending: set[float] = set()
        self.lo, self.hi = self._snap(axis.lo), self._snap(axis.hi)
        self.runs = 0
        self.done = False
        self.verdicts: dict[float, dict] = {}

    def _snap(self, x: float) -> float:
        return x if self._step is None else round(round(x / self._step) * self._step, 12)

    def ask(self) -> list[float]:
        """Points to run now (none while a bracket end or a midpoint is still running)."""
        if self.done or self._pending:
            return []
        todo = [x for x in (self.lo, self.hi) if x not in self._known]
        if not todo:
            if self._known[self.hi] or not self._known[self.lo] or self._narrow():
                self.done = True
                return []
            todo = [self._snap(0.5 * (self.lo + self.hi))]
        self._pending |= set(todo)
        return todo

    def _narrow(self) -> bool:
        width = self.hi - self.lo
        return width <= self.axis.tolerance + 1e-12 or (
            self._step is not None and width <= self._step + 1e-12
        )

    def tell(self, x: float, held: bool, verdict: dict | None = None) -> None:
        """A point's verdict: it moves the bracket."""
        self._pending.discard(x)
        self._known[x] = held
        self.runs += 1
        self.verdicts[x] = verdict or {}
        if x not in (self.lo, self.hi):
            if held:
                self.lo = x
            else:
                self.hi = x

    def result(self) -> dict[str, Any]:
        """The row of ``wingman margins`` for this axis and plant."""
        a = self.axis
        held_lo, held_hi = self._known.get(self.lo), self._known.get(self.hi)
        from wingman.validation.loop.flight import parse_plant

        kind, aircraft = parse_plant(self.plant)
        row = {
            "axis": a.name,
            "direction": a.direction,
            "plant": kind,
            "aircraft": aircraft,
            "tolerance": a.tolerance,
            "runs": self.runs,
            "range": [a.lo, a.hi],
        }
        if held_hi:
            row = {**row, "limit": a.limit} if a.limit else row
            return {**row, "critical": None, "held_up_to": self.hi, "bracket": None}
        if not held_lo:
            return {
                **row,
                "critical": self.lo,
                "held_up_to": None,
                "bracket": None,
                "note": f"not held even at {self.lo:g}",
            }
        return {
            **row,
            "critical": round(0.5 * (self.lo + self.hi), 12),
            "held_up_to": self.lo,
            "bracket": [self.lo, self.hi],
        }


@dataclass(frozen=True)
class Job:
    """One search: an axis on a plant, under base overrides (a validity map's row has some)."""

    axis: Axis
    plant: str
    overrides: tuple = ()  # sorted (key, value) pairs set under every point


def search_all(
    scenario_name: str,
    scenario: Scenario,
    axes: list[Axis],
    plants: list[str],
    workers: int | None,
    scheduler: str | None,
    seeds: int = 5,
    progress: bool = True,
    overrides: dict | None = None,
) -> list[dict[str, Any]]:
    """Run every (axis, plant) search on one pool or cluster; returns one row per search.

    ``overrides`` are scenario keys set under every point (``--set``).
    """
    base = tuple(sorted((overrides or {}).items()))
    jobs = [Job(a, p, base) for a in axes for p in plants if applies(a, p)]
    return run_jobs(scenario_name, scenario, jobs, workers, scheduler, seeds, progress)


def run_jobs(
    scenario_name: str,
    scenario: Scenario,
    jobs: list[Job],
    workers: int | None,
    scheduler: str | None,
    seeds: int = 5,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Advance every search of ``jobs`` together on one pool or cluster; one row per job."""
    jobs = [Job(within_airframe(j.axis, j.plant), j.plant, j.overrides) for j in jobs]
    rate = scenario.simulation.rate_hz
    searches = [
        Search(
            j.axis,
            j.plant,
            1.0 / rate if j.axis.name == "delay" else (1.0 if j.axis.integer else None),
        )
        for j in jobs
    ]
    started = time.perf_counter()
    total = 0
    with runner(workers, scheduler) as pool:
        running: dict[Any, tuple[Search, float, int]] = {}
        partial: dict[tuple[int, float], list[dict]] = {}

        def feed() -> None:
            for job, search in zip(jobs, searches, strict=True):
                for x in search.ask():
                    ov = {**dict(job.overrides), **axis_overrides(search.axis, x, scenario)}
                    stochastic = search.axis.name in STOCHASTIC
                    for k in range(seeds if stochastic else 1):
                        seed = scenario.simulation.seed + k if stochastic else None
                        fut = pool.submit(run_point, scenario_name, ov, search.plant, seed)
                        running[fut] = (search, x, seeds if stochastic else 1)

        feed()
        while running:
            for fut in pool.wait_any(running):
                search, x, need = running.pop(fut)
                got = partial.setdefault((id(search), x), [])
                got.append(fut.result())
                total += 1
                if len(got) == need:
                    held = all(v["held"] for v in got)
                    search.tell(x, held, got[0])
                    if progress:
                        print(
                            f"[{total} runs, {time.perf_counter() - started:.0f} s] "
                            f"{search.axis.label} {search.plant}: {x:g} "
                            f"{'held' if held else 'not held'} ({got[0]['verdict']})",
                            file=sys.stderr,
                        )
            feed()
    rows = [s.result() for s in searches]
    for job, row in zip(jobs, rows, strict=True):
        if job.overrides:
            row["at"] = dict(job.overrides)
    return rows


def axis_margin(
    name: str, overrides: dict, plant: str, axis_text: str, workers: int | None = 0
) -> dict[str, Any]:
    """One axis (``delay``, ``gust:tail``, ...) for one plant: its row (``critical``, ...).

    ``workers=0`` runs the bisection in this process (``wingman check``).
    """
    from wingman.controllers.stability import exact_delay_margin
    from wingman.validation.studies.certify import closed_loop

    s = load_scenario(name, overrides)
    exact_s, _, _ = exact_delay_margin(closed_loop(s))
    axis = parse_axes([axis_text], s, exact_s)[0]
    return search_all(name, s, [axis], [plant], workers, None, progress=False, overrides=overrides)[
        0
    ]


def margins_result(
    scenario_name: str,
    axis_texts: list[str],
    plants: list[str],
    workers: int | None = None,
    scheduler: str | None = None,
    seeds: int = 5,
    progress: bool = True,
) -> dict[str, Any]:
    """``wingman margins`` as a JSON-ready dict: the criterion, the predictions and the rows.

    Raises
    ------
    ScenarioError
        On a bad axis, an axis that does not apply to a plant that was asked for alone, or a
        bad plant.
    """
    from wingman.controllers.stability import exact_delay_margin
    from wingman.validation.studies.certify import closed_loop

    scenario = load_scenario(scenario_name)
    exact_s, _, _ = exact_delay_margin(closed_loop(scenario))
    axes = parse_axes(axis_texts, scenario, exact_s)
    for p in plants:
        if p != "ideal":
            from wingman.validation.loop.flight import check_flyable

            check_flyable(scenario, load_aircraft(p))
    for a in axes:
        if axis_texts and not any(applies(a, p) for p in plants):
            raise ScenarioError(
                f"--axis {a.label} does not apply to {', '.join(plants)} "
                "(turbulence needs a JSBSim aircraft)"
            )
    if not 1 <= seeds <= 100:
        raise ScenarioError(f"--seeds must be in [1, 100], got {seeds}")
    rows = search_all(scenario_name, scenario, axes, plants, workers, scheduler, seeds, progress)
    for row in rows:
        if row["axis"] == "delay":
            row["predicted"] = {"exact_delay_margin_s": exact_s}
    return {
        "scenario": scenario.name,
        "criterion": describe(scenario.criterion),
        "stochastic": f"{', '.join(STOCHASTIC)}: held at a value when all {seeds} seeds hold",
        "rows": rows,
    }
