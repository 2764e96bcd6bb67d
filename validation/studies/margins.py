"""How far each guarantee holds, axis by axis: measured margins (``wingman margins``).

Every search is a coarse scan of its range (:data:`SCAN_POINTS` points, all in one batch),
then bisection inside every bracket where the reading changes between neighbours, to a stated
tolerance: no search assumes a single crossing. The result is the *held set* (the union of
intervals of held sample points), every crossing with its bracket, and the first crossing from
the bottom of the range (``critical``, ``held_up_to``, ``bracket``), which bounds in
``wingman check`` use; a row with more than one crossing says it is not monotone. "Held" is
the reading of :func:`wingman.validation.loop.criterion.held_at` at the mission tolerance;
``by_tolerance`` reads the same points at 0.25-4x it. Every run is independent; the searches
of all axes and plants advance together on one local pool or Dask cluster (:class:`SearchSet`;
``wingman validate`` runs them on the pool of its other tasks). On the ideal model and the
point mass the points of a round fly as one batch (:func:`run_points`, :data:`BATCHED_AXES`);
a JSBSim search on those axes is located on its airframe's point mass first (:class:`Guided`,
multi-fidelity).

Axes (value, search range, tolerance):

* ``delay``: fixed ``delay.tau_s`` on the control grid, 0 to 1.5x the exact margin, 2 steps:
  the precision margin (held at the tolerance);
* ``stability``: the same delays with the initial errors x :data:`SMALL_ERRORS`, read as
  *stable* (converging or flat, whatever the residual): the stability boundary, where small
  errors start to grow, which a linear theory predicts;
* ``gust:DIR``: the amplitude of the scenario's 1-cosine gust (start and duration kept) in
  m/s, 0-30 m/s, 0.5 m/s, blowing ``head`` (against the leader's track), ``tail`` (along it),
  ``left``, ``right`` (toward that side of the track), ``up`` or ``down``;
* ``turbulence``: the MIL-spec severity index 1-7 (JSBSim; stochastic: held at a severity when
  every one of ``seeds`` seeded runs holds, :data:`STOCHASTIC_SEEDS` by default; the first
  seed alone when it holds at no tolerance, :meth:`Search.decided`), for aircraft trimmed
  1000 ft or more above ground;
* ``turbulence-wind``: the wind at 20 ft of the same model, 0-25 m/s, 0.5 m/s (light, moderate
  and severe are 15, 30 and 45 kt: 7.7, 15.4, 23.2 m/s), which sets the intensity below 1000 ft
  (stochastic as above), for aircraft trimmed up to 2000 ft above ground;
* ``initial-error``: the factor s on the scenario's initial position errors (s = 1 is the
  scenario as written), 0-4, 0.05;
* ``coupling``: the coupling gain a of Eq. 11, 0-10, 0.05;
* ``loss``: the Bernoulli loss probability per link and message (1 s timeout), 0-1, 0.02;
* ``broadcast``: the broadcast period of the followers' messages, 0-5 s, 0.1 s;
* ``count``: the number of followers of a chained vee (``formation.shape``), 1-64, 1;
* ``turn``: the rate of a sustained leader turn to the left from 10 s (deg/s), 0-10; on an
  aircraft up to the rate its bank limit allows at trim speed, ``g tan(phi_max) / V``. A gain,
  not a margin: scanned only, the row gives the steady error per deg/s (:func:`turn_gain`) and
  the rate from which a protection clips an aircraft's command;
* ``wind:DIR``: the speed of a steady uniform wind (``[wind]``) blowing ``head``, ``tail``,
  ``left`` or ``right`` relative to the leader's track, 0-30 m/s, 0.5 m/s, the leader holding
  its airspeed and heading (``leader.reference = "air"``: on the paper's ground reference the
  leader's airspeed moves with the wind, which the door bounds by the speed band);
* ``mass``: each aircraft's mass as a factor on its ``[loading]`` (``loading.mass_factor``),
  1-1.25, 0.01 (heavier climbs and accelerates less; beyond about 1.25 JSBSim cannot trim
  the c172p at 3000 m).
"""

from __future__ import annotations

import collections
import hashlib
import itertools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from wingman.validation import progress
from wingman.validation.loop.batch import batchable
from wingman.validation.loop.criterion import STABLE, TOLERANCE_FACTORS, describe, held_at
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
    "stability",
    "gust",
    "turbulence",
    "turbulence-wind",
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
    "turbulence-wind": (0.0, 25.0),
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
    "turbulence-wind": 0.5,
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
    "stability": (0.0, MAX_DELAY_S, "s"),
    "gust": (0.0, MAX_GUST_MPS, "m/s"),
    "turbulence": (1.0, 7.0, "(MIL-spec severity)"),
    "turbulence-wind": (0.0, 50.0, "m/s (wind at 20 ft)"),
    "initial-error": (0.0, 100.0, "x Table 3"),
    "coupling": (0.0, MAX_GAIN, ""),
    "loss": (0.0, 1.0, "(probability)"),
    "broadcast": (0.0, MAX_DELAY_S, "s"),
    "count": (1.0, float(MAX_FOLLOWERS), "followers"),
    "turn": (0.0, MANOEUVRE_RANGE["turn"], "deg/s"),
    "wind": (0.0, MAX_WIND_MPS, "m/s"),
    "mass": (0.5, 1.5, "x [loading]"),
}


def axes_help() -> str:
    """Every axis with its default range and bisection tolerance, for ``wingman margins --help``."""
    parts = []
    for axis in AXES:
        unit = LIMITS[axis][2]
        if axis in DEFAULT_RANGE:
            lo, hi = DEFAULT_RANGE[axis]
            text = f"{axis} {lo:g}-{hi:g} {unit} by {DEFAULT_TOLERANCE[axis]:g}".rstrip()
        else:
            text = f"{axis} (s, to {DELAY_SEARCH_FACTOR:g}x the exact margin, "
            steps = DELAY_TOLERANCE_STEPS[axis]
            text += f"{steps} control step{'s' if steps != 1 else ''})"
        if axis == "gust":
            text = text.replace("gust", "gust:" + "|".join(GUST_DIRECTIONS), 1)
        elif axis == "wind":
            text = text.replace("wind", "wind:" + "|".join(WIND_DIRECTIONS), 1)
        parts.append(text)
    return "; ".join(parts)


SCAN_POINTS = 9  # the coarse scan of every search: both ends and 7 points between, one batch
DELAY_SEARCH_FACTOR = 1.5  # the delay search goes up to this x the exact margin
DELAY_TOLERANCE_STEPS = {"delay": 2, "stability": 1}  # bisection ends at this many steps
STOCHASTIC = ("turbulence", "turbulence-wind")
STOCHASTIC_SEEDS = 10  # seeds of a stochastic point (at least 10 wherever randomness decides)
FIRST_SEEDS = 1  # seeds of a stochastic point's first round; the rest only if it may hold
# JSBSim's MIL-F-8785C turbulence (FGWinds, milspec and tustin) takes its intensity from the
# severity above 2000 ft above ground and from the wind at 20 ft alone below 1000 ft; between
# the two it interpolates. An axis that does not reach a plant's trim height is not searched.
SEVERITY_FROM_M = 1000 * 0.3048
WIND_20FT_UP_TO_M = 2000 * 0.3048
GAIN_AXES = ("turn",)  # axes whose effect is a gain (the steady turn error), scanned only
SMALL_ERRORS = 0.25  # initial errors x this for the stability boundary (out of saturation)
BATCHED_AXES = ("delay", "stability", "gust", "initial-error")  # points differ in batch.VARIED
MAX_BATCH = 64  # points per batched task (the ideal model, the point mass)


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
        if name in ("delay", "stability"):
            hi = math.ceil(DELAY_SEARCH_FACTOR * max(exact_margin_s, 1.0) * rate) / rate
            lo, tol = 0.0, DELAY_TOLERANCE_STEPS[name] / rate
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
    """Whether an axis can be searched on a plant: turbulence and mass need an aircraft.

    The turbulence severity moves JSBSim's turbulence only at or above
    :data:`SEVERITY_FROM_M` above ground, the wind at 20 ft only up to
    :data:`WIND_20FT_UP_TO_M`, so each applies to the aircraft trimmed in its band.
    """
    if axis.name not in ("turbulence", "turbulence-wind", "mass"):
        return True
    if plant == "ideal":
        return False
    if axis.name == "mass":
        return True
    from wingman.validation.loop.flight import parse_plant

    height_m = load_aircraft(parse_plant(plant)[1]).trim.altitude_m  # over flat sea-level ground
    if axis.name == "turbulence":
        return height_m >= SEVERITY_FROM_M
    return height_m <= WIND_20FT_UP_TO_M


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
    if axis.name in ("delay", "stability"):
        small = {}
        if axis.name == "stability":  # small errors: the initial ones x SMALL_ERRORS
            small = axis_overrides(Axis("initial-error", None, 0, 1, 1), SMALL_ERRORS, scenario)
        return {"delay.kind": "fixed", "delay.tau_s": value, **small}
    if axis.name == "gust":
        if value == 0:  # no gust, whatever its direction: the same run on every gust axis
            return {"gust.amplitude_mps": 0.0}
        return {
            "gust.amplitude_mps": value,
            "gust.direction": gust_vector(scenario, axis.direction),
        }
    if axis.name == "turbulence":
        return {"turbulence.kind": "milspec", "turbulence.severity": round(value)}
    if axis.name == "turbulence-wind":
        return {"turbulence.kind": "milspec", "turbulence.wind_20ft_mps": value}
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
    scenario is adapted to the aircraft as in ``wingman fly``. On an aircraft plant the verdict
    carries ``saturation_fraction``: the share of follower samples whose command the envelope
    protections clipped, over the run and over the residual's window (``late_...``).
    """
    from wingman.validation.loop.flight import fly_alone, parse_plant
    from wingman.validation.loop.simulate import simulate

    ov = dict(overrides) if seed is None else {**overrides, "simulation.seed": seed}
    s = load_scenario(name, ov)
    kind, aircraft = parse_plant(plant)
    # a verdict reads no log but the clipped flags: JSBSim keeps no other
    run = simulate(s)[0] if kind == "ideal" else fly_alone(s, load_aircraft(aircraft), kind, False)
    return _verdict(run, (run.extras or {}).get("clipped"), s.criterion.window_s)


def run_points(name: str, overrides: list[dict], plant: str) -> list[dict[str, Any]]:
    """The points of one round of a search flown as one batch; :func:`run_point` for each.

    For the plants that step runs together, ``ideal`` and ``pointmass:NAME``, and points that
    differ only in what :mod:`validation.loop.batch` lets a batch's runs differ in (fixed
    delay, gust, initial positions; :func:`batched_axis`). Each verdict equals
    :func:`run_point`'s of the same point to round-off.
    """
    from wingman.validation.loop.flight import fly_runs

    if plant != "ideal" and not plant.startswith("pointmass:"):
        raise ValueError(f"plant {plant!r} flies one run at a time (ideal or pointmass:NAME)")
    runs = [load_scenario(name, ov) for ov in overrides]
    flown = fly_runs(runs, plant)
    out = []
    for r, run in enumerate(flown):
        clipped = (run.extras or {}).get("clipped")
        if clipped is not None and clipped.ndim == 3:  # (K, R, M): this run's, as if alone
            clipped = clipped[: len(run.t_s) - (run.failure is None), r]
        out.append(_verdict(run, clipped, runs[r].criterion.window_s))
    return out


def timed(fn: Callable, *args: Any) -> tuple[Any, float]:
    """``fn(*args)`` and the seconds it took, in the worker that ran it."""
    start = time.perf_counter()
    value = fn(*args)
    return value, time.perf_counter() - start


def batch_shared(overrides: dict) -> dict:
    """The overrides a batch's runs must share: all but the keys a batch may vary."""
    return {k: v for k, v in overrides.items() if not batchable([k]) or k == "delay.kind"}


def _verdict(run, clipped: np.ndarray | None, window_s: float) -> dict[str, Any]:
    """The verdict of a run as a dict, with its saturation fractions on an aircraft plant."""
    out = run.verdict.as_dict()
    if clipped is not None and len(clipped):
        late = run.t_s[: len(clipped)] >= run.t_s[len(clipped) - 1] - window_s
        out["saturation_fraction"] = float(np.mean(clipped[:, 1:]))
        out["late_saturation_fraction"] = float(np.mean(clipped[late, 1:]))
    return out


def batched_axis(axis: Axis, plant: str) -> bool:
    """Whether a search's points fly as batches (:func:`run_points`) on ``plant``.

    On the plants that step runs together (ideal, point mass), for the axes whose points
    differ only in what a batch's runs may (:data:`BATCHED_AXES`), under base overrides (a
    validity map's) that every point shares.
    """
    if plant != "ideal" and not plant.startswith("pointmass:"):
        return False
    return axis.name in BATCHED_AXES


def reading(kind: str, tolerance_m: float | None = None) -> Callable[[list[dict]], bool]:
    """What a search locates, on the verdicts of a point (one per seed).

    ``held``: every seed held at ``tolerance_m`` (:func:`held_at`; default each verdict's own
    tolerance); ``stable``: every seed's stability class converging or flat, whatever its
    residual, with no envelope protection clipping a command over the residual's window (a
    limit cycle that saturation bounds is not small-signal stability): the stability boundary.
    """
    if kind == "stable":
        return lambda vs: all(
            v.get("verdict") in STABLE and not v.get("late_saturation_fraction") for v in vs
        )
    return lambda vs: all(
        held_at(v, v.get("tolerance_m", math.inf) if tolerance_m is None else tolerance_m)
        for v in vs
    )


def held_intervals(values: list[float], held: list[bool]) -> list[list[float]]:
    """Runs of consecutive held sample points, as ``[first, last]`` pairs (sorted values)."""
    out: list[list[float]] = []
    for x, h in zip(values, held, strict=True):
        if h and out and out[-1][2]:
            out[-1][1] = x
        elif h:
            out.append([x, x, True])
        elif out:
            out[-1][2] = False
    return [[a, b] for a, b, _ in out]


def held_set_text(values: list[float], held: list[bool]) -> str:
    """``held on 0-5, 6.25; not held on 5.5-6.1, 6.29-10`` from sampled points."""

    def spans(flag: bool) -> str:
        runs = held_intervals(values, [h == flag for h in held])
        return ", ".join(f"{a:g}" if a == b else f"{a:g}-{b:g}" for a, b in runs)

    parts = [f"held on {spans(True)}" if any(held) else "held nowhere"]
    if not all(held):
        parts.append(f"not held on {spans(False)}")
    return "; ".join(parts)


def read_points(values: list[float], held: list[bool]) -> dict[str, Any]:
    """The held set of sampled points and its crossings, first crossing first.

    ``critical`` is the midpoint of the first bracket where a held point is followed by a
    point not held (from the bottom of the range), ``held_up_to`` the held point below it;
    ``monotone`` says there is at most that one crossing.
    """
    crossings = [
        {"kind": "lost" if a_held else "regained", "bracket": [a, b]}
        for (a, a_held), (b, b_held) in itertools.pairwise(zip(values, held, strict=True))
        if a_held != b_held
    ]
    first = next((c for c in crossings if c["kind"] == "lost"), None)
    out: dict[str, Any] = {
        "held_set": held_intervals(values, held),
        "crossings": crossings,
        "monotone": len(crossings) <= 1 and (held[0] or not any(held)),
        "held_set_text": held_set_text(values, held),
    }
    if not held[0]:
        return {**out, "critical": values[0], "held_up_to": None, "bracket": None}
    if first is None:
        return {**out, "critical": None, "held_up_to": values[-1], "bracket": None}
    lo, hi = first["bracket"]
    return {**out, "critical": round(0.5 * (lo + hi), 12), "held_up_to": lo, "bracket": [lo, hi]}


class Search:
    """A coarse scan of the range in one batch, then bisection inside every bracket.

    ``ask()`` gives the points to run now, ``tell(value, verdicts)`` takes a point's verdicts
    (one per seed); when ``done``, ``result()`` gives the row. The scan has
    :data:`SCAN_POINTS` points across the range (fewer on an integer axis with fewer values);
    every pair of neighbours whose reading differs is a bracket, bisected (all brackets in one
    batch per round) until narrower than the axis tolerance. Points on an integer axis, or on
    the control grid for the delay, are rounded to it (``step``). A gain axis (``turn``) is
    scanned only.
    """

    def __init__(
        self, axis: Axis, plant: str, step: float | None, read: str = "held", scan: bool = False
    ) -> None:
        self.axis, self.plant, self._step, self.read = axis, plant, step, read
        self._reading = reading(read)
        self._scan_only = scan
        self.points: dict[float, list[dict]] = {}
        self._pending: set[float] = set()
        self.runs = 0
        self.done = False

    def _snap(self, x: float) -> float:
        return x if self._step is None else round(round(x / self._step) * self._step, 12)

    def _scan(self) -> list[float]:
        a = self.axis
        return sorted({self._snap(x) for x in np.linspace(a.lo, a.hi, SCAN_POINTS)})

    @property
    def flying(self) -> str:
        """The plant the points asked now are for (a guided search's locator, then its own)."""
        return self.plant

    def ask(self) -> list[float]:
        """Points to run now (none while the last batch is still running)."""
        if self.done or self._pending:
            return []
        todo = [x for x in self._scan() if x not in self.points]
        if not todo and not self._scan_only:
            todo = self._bisect()
        if not todo:
            self.done = True
        self._pending |= set(todo)
        return todo

    def _bisect(self, pairs: list[tuple[float, float]] | None = None) -> list[float]:
        """The midpoint of every bracket (neighbours read differently) wider than the tolerance.

        ``pairs``: only these pairs of neighbouring points (default all).
        """
        todo = []
        values = sorted(self.points)
        held = [self._reading(self.points[x]) for x in values]
        allowed = None if pairs is None else set(pairs)
        for (a, ha), (b, hb) in itertools.pairwise(zip(values, held, strict=True)):
            mid = self._snap(0.5 * (a + b))
            if allowed is not None and (a, b) not in allowed:
                continue
            if ha != hb and not self._narrow(a, b) and mid not in self.points:
                todo.append(mid)
        return todo

    def _narrow(self, lo: float, hi: float) -> bool:
        width = hi - lo
        return width <= self.axis.tolerance + 1e-12 or (
            self._step is not None and width <= self._step + 1e-12
        )

    def decided(self, verdicts: list[dict]) -> bool:
        """Whether more seeds cannot change what a point reads: a seed holds at no tolerance.

        Every reading is "every seed holds" (at the mission tolerance and at each of
        :data:`TOLERANCE_FACTORS` x it; stable, for the stability boundary): one seed not held
        at the largest tolerance, or not stable, makes the point not held at every one.
        """
        mission = verdicts[0].get("tolerance_m") if verdicts else None
        if self.read != "held" or not mission:
            return not self._reading(verdicts)
        return not reading("held", max(TOLERANCE_FACTORS) * mission)(verdicts)

    def tell(self, x: float, verdicts: list[dict]) -> None:
        """A point's verdicts, one per seed."""
        self._pending.discard(x)
        self.points[x] = verdicts
        self.runs += len(verdicts)

    def result(self) -> dict[str, Any]:
        """The row of ``wingman margins`` for this axis and plant."""
        a = self.axis
        from wingman.validation.loop.flight import parse_plant

        kind, aircraft = parse_plant(self.plant)
        values = sorted(self.points)
        row: dict[str, Any] = {
            "axis": a.name,
            "direction": a.direction,
            "plant": kind,
            "aircraft": aircraft,
            "reading": self.read,
            "tolerance": a.tolerance,
            "runs": self.runs,
            "range": [a.lo, a.hi],
            "points": [_point(x, self.points[x], self._reading) for x in values],
        }
        if a.limit:
            row["limit"] = a.limit
        if self._scan_only:
            return {**row, **turn_gain(row["points"])}
        held = [self._reading(self.points[x]) for x in values]
        row.update(read_points(values, held))
        if not held[0]:
            row["note"] = f"not held even at {values[0]:g}"
        elif not row["monotone"]:
            row["note"] = f"not monotone: {row['held_set_text']}"
        mission = next((v[0].get("tolerance_m") for v in self.points.values() if v), None)
        if self.read == "held" and mission:
            row["by_tolerance"] = {
                f"{k:g}": _brief(
                    read_points(
                        values, [reading("held", k * mission)(self.points[x]) for x in values]
                    )
                )
                for k in TOLERANCE_FACTORS
            }
        return row


class Guided(Search):
    """A JSBSim search guided by the point mass of the same airframe (multi-fidelity).

    The point mass (the ``locator``) flies the coarse scan, all its points in one batch.
    JSBSim then flies the two ends of the range; where the two read the low end differently
    and JSBSim's residual above the point mass's there explains it (:attr:`offset_m`: a limit
    cycle, a trim offset, which the point mass has not), the point mass's residuals are raised
    by it at every point; and JSBSim flies both ends of every scan cell in which the point
    mass's (so corrected) reading changes, at the mission tolerance or at any of
    :data:`TOLERANCE_FACTORS` x it (the brackets a row reports). Where JSBSim reads a scan
    point differently from the point mass, the search widens on JSBSim: it flies that point's
    neighbours on the scan, until every disagreeing point has both flown. It bisects inside
    every scan cell whose two ends JSBSim reads differently, as :class:`Search` does. So every
    bracket is a cell of the unguided search's scan and bisection, with JSBSim's reading
    changing inside it: on a reading that does not change between neighbouring JSBSim points
    without the point mass's changing too, the rows are the unguided search's, with the scan
    cells where neither plant changes left unflown on JSBSim. The row keeps the locator's
    reading (``locator``), the scan points at which the two plants disagree
    (``disagreements``) and whether the search widened (``widened``); ``runs`` counts the
    JSBSim runs.

    The point mass is no cheaper than JSBSim run for run (a 60-s `small-signal` c172p run
    alone: 1.76 s, JSBSim's without logs 0.87 s); it pays in a batch, and so it flies only the
    scan (one batch), not the bisection (a batch per round).
    """

    def __init__(self, axis: Axis, plant: str, step: float | None, read: str, locator: Search):
        super().__init__(axis, plant, step, read)
        self.locator = locator
        self._started = False
        self._widened = False
        self.offset_m: float | None = None  # the locator's residual correction, once known

    @property
    def flying(self) -> str:
        """The point mass while the locator searches, then the JSBSim aircraft."""
        return self.locator.plant if not self.locator.done else self.plant

    def tell(self, x: float, verdicts: list[dict]) -> None:
        """A point's verdicts, for the locator while it searches."""
        if not self.locator.done:
            self.locator.tell(x, verdicts)
        else:
            super().tell(x, verdicts)

    def signature(self, verdicts: list[dict]) -> tuple[bool, ...]:
        """What a point reads: the search's reading, and held at each tolerance factor."""
        mission = verdicts[0].get("tolerance_m") if verdicts else None
        if self.read != "held" or not mission:
            return (self._reading(verdicts),)
        return (
            self._reading(verdicts),
            *(reading("held", k * mission)(verdicts) for k in TOLERANCE_FACTORS),
        )

    def located(self, x: float, offset_m: float | None = None) -> list[dict]:
        """The locator's verdicts at a scan point, the residual raised by ``offset_m``.

        ``offset_m`` defaults to :attr:`offset_m` (0 until it is known).
        """
        off = (self.offset_m if offset_m is None else offset_m) or 0.0
        return [
            v
            if v.get("residual_max_m") is None
            else {**v, "residual_max_m": v["residual_max_m"] + off}
            for v in self.locator.points[x]
        ]

    def _correct(self, lo: float) -> float:
        """JSBSim's residual above the locator's at the low end, where it explains their readings.

        What the point mass has not (a limit cycle, a trim offset), taken to be the same at
        every point of the range. 0 where the two plants read the low end alike (a small
        offset would only move the locator's readings at the finest tolerances, which JSBSim
        would then have to widen on), where JSBSim's run there is not stable or a residual is
        missing, and for the stability boundary (which reads no residual).
        """
        jsb, loc = self.points[lo], self.locator.points[lo]
        if self.read != "held" or self.signature(jsb) == self.signature(loc):
            return 0.0
        res_j = [v.get("residual_max_m") for v in jsb]
        res_l = [v.get("residual_max_m") for v in loc]
        if None in res_j or None in res_l or not all(v.get("verdict") in STABLE for v in jsb):
            return 0.0
        off = max(0.0, max(res_j) - max(res_l))
        return off if self.signature(self.located(lo, off)) == self.signature(jsb) else 0.0

    def disagreements(self) -> list[float]:
        """The scan points flown on both plants whose readings differ.

        The locator's read with its residual corrected by :attr:`offset_m`.
        """
        loc = self.locator.points
        return [
            x
            for x in sorted(self.points)
            if x in loc and self.signature(self.points[x]) != self.signature(self.located(x))
        ]

    def ask(self) -> list[float]:
        """The locator's scan, then JSBSim's points (see the class)."""
        if not self.locator.done:
            todo = self.locator.ask()
            if todo or not self.locator.done:
                return todo
        if self.done or self._pending:
            return []
        scan = sorted(self.locator.points)
        if not self._started:  # the range's ends first: the low end gives the correction
            self._started = True
            todo = {scan[0], scan[-1]}
        elif self.offset_m is None:
            self.offset_m = self._correct(scan[0])
            sig = [self.signature(self.located(x)) for x in scan]
            todo = set()
            for i in range(len(scan) - 1):
                if sig[i] != sig[i + 1]:
                    todo |= {scan[i], scan[i + 1]}
            todo -= set(self.points)
            if not todo:  # no cell to fly: go on to the widening
                return self.ask()
        else:
            todo = set()
            for x in self.disagreements():  # widen: the point's neighbours on the scan
                i = scan.index(x)
                todo |= {scan[j] for j in (i - 1, i + 1) if 0 <= j < len(scan)}
            todo -= set(self.points)
            self._widened |= bool(todo)
            within = [
                (a, b)
                for a, b in itertools.pairwise(sorted(self.points))
                if not any(a < x < b for x in scan)
            ]
            todo |= set(self._bisect(within))
        out = sorted(todo)
        if not out:
            self.done = True
        self._pending |= set(out)
        return out

    def result(self) -> dict[str, Any]:
        """The JSBSim row, with the locator's reading and the disagreements."""
        row = super().result()
        values = sorted(self.locator.points)
        read = read_points(values, [self._reading(self.locator.points[x]) for x in values])
        row["locator"] = {
            "plant": self.locator.plant,
            "runs": self.locator.runs,
            "residual_offset_m": self.offset_m,
            **{k: read[k] for k in ("critical", "bracket", "held_set_text")},
        }
        row["disagreements"] = self.disagreements()
        row["widened"] = self._widened
        return row


def _brief(r: dict[str, Any]) -> dict[str, Any]:
    keys = ("critical", "held_up_to", "bracket", "monotone", "held_set_text")
    return {k: r[k] for k in keys}


def _point(x: float, verdicts: list[dict], read: Callable[[list[dict]], bool]) -> dict[str, Any]:
    """One sampled point of a search: its reading and the verdicts' numbers (worst seed)."""
    res = [v.get("residual_max_m") for v in verdicts]
    sat = [v["late_saturation_fraction"] for v in verdicts if "late_saturation_fraction" in v]
    return {
        "value": x,
        "reading": read(verdicts),
        "verdicts": sorted({v.get("verdict") for v in verdicts}),
        "held": sum(bool(v.get("held")) for v in verdicts),
        "seeds": len(verdicts),
        "residual_max_m": None if None in res else max(res),
        "growth_rate_per_s": verdicts[0].get("growth_rate_per_s") if len(verdicts) == 1 else None,
        "growth_rate_ci_per_s": verdicts[0].get("growth_rate_ci_per_s")
        if len(verdicts) == 1
        else None,
        "late_saturation_fraction": max(sat) if sat else None,
        "failure": next((v["reason"] for v in verdicts if v.get("verdict") == "failed"), None),
    }


def turn_gain(points: list[dict]) -> dict[str, Any]:
    """The steady turn error per deg/s of leader turn rate, fitted over the scan.

    Least squares through the origin over the stable points whose late window no envelope
    protection clipped (the linear regime), with ``r2`` (1 is a line) and the worst relative
    deviation of a point from the line; ``protection_from_deg_s`` is the smallest scanned rate
    at which an aircraft's protection clipped its command over the residual's window.
    """
    clipped = [p["value"] for p in points if (p["late_saturation_fraction"] or 0) > 0]
    linear = [
        p
        for p in points
        if p["verdicts"]
        and set(p["verdicts"]) <= set(STABLE)
        and p["value"] > 0
        and (p["late_saturation_fraction"] or 0) == 0
        and p["residual_max_m"] is not None
    ]
    out: dict[str, Any] = {
        "protection_from_deg_s": min(clipped) if clipped else None,
        "gain_m_per_deg_s": None,
        "gain_r2": None,
        "gain_worst_deviation": None,
        "gain_points": len(linear),
    }
    if len(linear) >= 2:
        x = np.array([p["value"] for p in linear])
        y = np.array([p["residual_max_m"] for p in linear])
        k = float(x @ y / (x @ x))
        ss = float(((y - y.mean()) ** 2).sum())
        out["gain_m_per_deg_s"] = k
        out["gain_r2"] = 1 - float(((y - k * x) ** 2).sum()) / ss if ss > 0 else 1.0
        out["gain_worst_deviation"] = float(np.max(np.abs(y - k * x) / (k * x)))
    return out


def guide(scenario: Scenario, plant: str) -> str | None:
    """The locator of a JSBSim plant's searches: its airframe's point mass, where it has one.

    None for the ideal model and the point mass themselves, and for an aircraft whose point
    mass cannot fly the scenario (not identified, a mixed fleet).
    """
    from wingman.validation.loop.flight import check_flyable, parse_plant

    kind, aircraft = parse_plant(plant)
    if kind != "jsbsim":
        return None
    try:
        check_flyable(scenario, load_aircraft(aircraft), "pointmass")
    except ScenarioError:
        return None
    return f"pointmass:{aircraft}"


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
    seeds: int = STOCHASTIC_SEEDS,
    progress: bool = True,
    overrides: dict | None = None,
    cache=None,
    guided: bool = True,
) -> list[dict[str, Any]]:
    """Run every (axis, plant) search on one pool or cluster; returns one row per search.

    ``overrides`` are scenario keys set under every point (``--set``); ``cache`` keeps the
    finished runs, ``guided`` the multi-fidelity searches (:func:`run_jobs`).
    """
    base = tuple(sorted((overrides or {}).items()))
    jobs = [Job(a, p, base) for a in axes for p in plants if applies(a, p)]
    return run_jobs(
        scenario_name, scenario, jobs, workers, scheduler, seeds, progress, cache, guided
    )


def run_jobs(
    scenario_name: str,
    scenario: Scenario,
    jobs: list[Job],
    workers: int | None,
    scheduler: str | None,
    seeds: int = STOCHASTIC_SEEDS,
    progress: bool = True,
    cache=None,
    guided: bool = True,
) -> list[dict[str, Any]]:
    """Advance every search of ``jobs`` together on one pool or cluster; one row per job.

    With a ``cache`` (:class:`~wingman.validation.studies.cache.ResultCache`) a point already
    flown with the same inputs is read instead of flown. The points of a search on the ideal
    model or a point mass fly as one batch per round (:func:`run_points`, for
    :data:`BATCHED_AXES`); with ``guided``, a JSBSim search on those axes is located on the
    airframe's point mass first (:class:`Guided`, :func:`guide`).
    """
    searches = SearchSet(scenario_name, scenario, jobs, seeds, progress, cache, guided)
    with runner(workers, scheduler) as pool:
        searches.feed(pool)
        while searches.running:
            for task in pool.wait_any(list(searches.running)):
                searches.collect(task)
            searches.feed(pool)
    return searches.rows()


class SearchSet:
    """Every search of ``jobs``, fed to a runner that may be running other tasks too.

    ``feed(pool)`` submits the points the searches ask for now (reading the ``cache`` first),
    ``collect(task)`` hands a finished task's verdicts to its searches, ``running`` holds the
    tasks in flight and ``rows()`` the rows once none is. :func:`run_jobs` drives it on a
    runner of its own; ``wingman validate`` on the pool of its other tasks.
    """

    def __init__(
        self,
        scenario_name: str,
        scenario: Scenario,
        jobs: list[Job],
        seeds: int = STOCHASTIC_SEEDS,
        progress: bool = True,
        cache=None,
        guided: bool = True,
    ) -> None:
        self.jobs = [Job(within_airframe(j.axis, j.plant), j.plant, j.overrides) for j in jobs]
        self._name, self._scenario, self._seeds = scenario_name, scenario, seeds
        self._progress, self._cache = progress, cache
        rate = scenario.simulation.rate_hz
        guides = {p: guide(scenario, p) for p in {j.plant for j in self.jobs}} if guided else {}

        def search(j: Job) -> Search:
            step = (
                1.0 / rate
                if j.axis.name in ("delay", "stability")
                else (1.0 if j.axis.integer else None)
            )
            read = "stable" if j.axis.name == "stability" else "held"
            locator = guides.get(j.plant)
            if locator is not None and batched_axis(j.axis, locator):
                scan = Search(j.axis, locator, step, read, scan=True)
                return Guided(j.axis, j.plant, step, read, scan)
            return Search(j.axis, j.plant, step, read, scan=j.axis.name in GAIN_AXES)

        self.searches = [search(j) for j in self.jobs]
        self.running: dict[Any, list[tuple[str, str]]] = {}  # task -> its runs' keys, kinds
        self._waiting: dict[str, list[tuple]] = {}  # key in flight -> the points it is for
        self._partial: dict[tuple[int, str, float], list[dict]] = {}
        self._asked: dict[tuple[int, str, float], int] = {}  # seeds asked of a point so far
        self._more: list[tuple[Job, Search, float]] = []  # points owed the rest of their seeds
        self.flown: collections.Counter = collections.Counter()  # runs flown, by kind
        self.seconds: collections.Counter = collections.Counter()  # their time, by kind
        self._started = self._last_line = time.perf_counter()
        self.total = 0

    def _key(self, fn: str, resolved: str, plant: str, seed: int | None) -> str:
        """A run's identity: the resolved scenario's repr (not its overrides), plant, seed."""
        args = (resolved, plant, seed)
        if self._cache is not None:
            return self._cache.key(fn, args)
        return hashlib.sha256(repr((fn, *args)).encode()).hexdigest()

    def feed(self, pool) -> None:
        """Submit every point the searches ask for now (a batch per round where they batch).

        A run already stored (the cache) is read; one already in flight for another point
        (the same resolved scenario, plant and seed: no gust on every gust axis) is shared. A
        stochastic point flies :data:`FIRST_SEEDS` seeds first and the rest of its seeds only
        when those leave its reading open (:meth:`Search.decided`).
        """
        again = True
        while again:  # points read from the cache may settle a search's next batch
            again = False
            batches: dict[tuple, list[tuple[dict, str, str]]] = {}  # (overrides, key, kind)
            asks = [
                (job, search, x)
                for job, search in zip(self.jobs, self.searches, strict=True)
                for x in search.ask()
            ]
            asks += self._more
            self._more = []
            for job, search, x in asks:
                plant = search.flying
                together = batched_axis(search.axis, plant)
                ov = {**dict(job.overrides), **axis_overrides(search.axis, x, self._scenario)}
                stochastic = search.axis.name in STOCHASTIC
                need = self._seeds if stochastic else 1
                point = (id(search), plant, x)
                done = self._asked.get(point, 0)
                round_ = (min(need, FIRST_SEEDS) if done == 0 else need) if stochastic else 1
                self._asked[point] = round_
                resolved = repr(load_scenario(self._name, ov))
                for k in range(done, round_):
                    seed = self._scenario.simulation.seed + k if stochastic else None
                    fn = "run_points" if together else "run_point"
                    key = self._key(fn, resolved, plant, seed)
                    listener = (search, x, need, plant, job)
                    if key in self._waiting:  # in flight for another point: share it
                        self._waiting[key].append(listener)
                        continue
                    hit = self._cache.get(key) if self._cache is not None else None
                    if hit is not None:
                        again |= self._settle(*listener, hit)
                        continue
                    self._waiting[key] = [listener]
                    kind = self._kind(search, plant)
                    self.flown[kind] += 1
                    if together:  # with the points that share everything else
                        shared = repr(sorted(batch_shared(ov).items()))
                        batches.setdefault((plant, shared), []).append((ov, key, kind))
                        continue
                    args = (run_point, self._name, ov, plant, seed)
                    self.running[pool.submit(timed, *args, stored=False)] = [(key, kind)]
            for (plant, _), points in batches.items():  # one task per MAX_BATCH points
                for c in range(0, len(points), MAX_BATCH):
                    chunk = points[c : c + MAX_BATCH]
                    args = (run_points, self._name, [p[0] for p in chunk], plant)
                    task = pool.submit(timed, *args, stored=False)
                    self.running[task] = [(p[1], p[2]) for p in chunk]
            again |= bool(self._more)

    @staticmethod
    def _kind(search: Search, plant: str) -> str:
        """What a run is flown for: JSBSim, a guided search's locator, or a cheap plant."""
        from wingman.validation.loop.flight import parse_plant

        if isinstance(search, Guided) and plant == search.locator.plant:
            return "locator"
        return "jsbsim" if parse_plant(plant)[0] == "jsbsim" else "cheap"

    def collect(self, task) -> None:
        """A finished task's verdicts to their points (and to the cache)."""
        runs = self.running.pop(task)
        verdicts, took_s = task.result()
        verdicts = verdicts if isinstance(verdicts, list) else [verdicts]
        for (key, kind), verdict in zip(runs, verdicts, strict=True):
            self.seconds[kind] += took_s / len(runs)  # a batch's time shared by its runs
            if self._cache is not None:
                self._cache.put(key, verdict)
            for listener in self._waiting.pop(key):
                self._settle(*listener, verdict)

    def _settle(
        self, search: Search, x: float, need: int, plant: str, job: Job, verdict: dict
    ) -> bool:
        """One seed's verdict of a point; True when the point is complete."""
        point = (id(search), plant, x)
        got = self._partial.setdefault(point, [])
        got.append(verdict)
        self.total += 1
        if len(got) < self._asked[point]:
            return False
        if len(got) < need and not search.decided(got):
            self._more.append((job, search, x))  # the rest of its seeds, on the next feed
            return False
        search.tell(x, got)
        log, now = progress.logger(), time.perf_counter()
        # a line at most every LINE_EVERY_S (-v: every one), as progress.Progress draws them
        shown = self._progress and now - self._last_line >= progress.LINE_EVERY_S
        level = logging.INFO if shown else logging.DEBUG
        if log.isEnabledFor(level):
            self._last_line = now
            p = _point(x, got, search._reading)
            log.log(
                level,
                f"[{self.total} runs, {time.perf_counter() - self._started:.0f} s] "
                f"{search.axis.label} {plant}: {x:g} "
                f"{search.read if p['reading'] else 'not ' + search.read} "
                f"({', '.join(p['verdicts'])})",
            )
        return True

    def rows(self) -> list[dict[str, Any]]:
        """One row per job (the validity maps' with the overrides they were searched at)."""
        rows = [s.result() for s in self.searches]
        for job, row in zip(self.jobs, rows, strict=True):
            if job.overrides:
                row["at"] = dict(job.overrides)
        return rows


def axis_margin(
    name: str,
    overrides: dict,
    plant: str,
    axis_text: str,
    workers: int | None = 0,
    guided: bool = True,
) -> dict[str, Any]:
    """One axis (``delay``, ``gust:tail``, ...) for one plant: its row (``critical``, ...).

    ``workers=0`` runs the bisection in this process (``wingman check``); ``guided`` locates
    a JSBSim search on the point mass first (:class:`Guided`).
    """
    from wingman.controllers.stability import exact_delay_margin
    from wingman.validation.studies.certify import closed_loop

    s = load_scenario(name, overrides)
    exact_s, _, _ = exact_delay_margin(closed_loop(s))
    axis = parse_axes([axis_text], s, exact_s)[0]
    return search_all(
        name, s, [axis], [plant], workers, None, progress=False, overrides=overrides, guided=guided
    )[0]


def margins_result(
    scenario_name: str,
    axis_texts: list[str],
    plants: list[str],
    workers: int | None = None,
    scheduler: str | None = None,
    seeds: int = STOCHASTIC_SEEDS,
    progress: bool = True,
    cache=None,
    guided: bool = True,
) -> dict[str, Any]:
    """``wingman margins`` as a JSON-ready dict: the criterion, the predictions and the rows.

    ``guided``: JSBSim searches are located on the point mass first (:class:`Guided`).

    ``cache`` (:class:`~wingman.validation.studies.cache.ResultCache`) keeps every finished
    run as it ends and gives it back instead of flying it again: after an interrupt, the same
    command takes the same path to the same rows.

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
            from wingman.validation.loop.flight import check_flyable, parse_plant

            kind, name = parse_plant(p)
            check_flyable(scenario, load_aircraft(name), kind)
    for a in axes:
        if axis_texts and not any(applies(a, p) for p in plants):
            raise ScenarioError(
                f"--axis {a.label} does not apply to {', '.join(plants)} (turbulence and mass "
                "need an aircraft; JSBSim's turbulence takes its intensity from the severity "
                f"only from {SEVERITY_FROM_M:.1f} m (1000 ft) above ground, from the wind at "
                f"20 ft, turbulence-wind, only up to {WIND_20FT_UP_TO_M:.1f} m (2000 ft))"
            )
    if not 1 <= seeds <= 100:
        raise ScenarioError(f"--seeds must be in [1, 100], got {seeds}")
    rows = search_all(
        scenario_name,
        scenario,
        axes,
        plants,
        workers,
        scheduler,
        seeds,
        progress,
        cache=cache,
        guided=guided,
    )
    for row in rows:
        if row["axis"] in ("delay", "stability"):
            row["predicted"] = {"exact_delay_margin_s": exact_s}
    return {
        "scenario": scenario.name,
        "criterion": describe(scenario.criterion),
        "stochastic": (
            f"{', '.join(STOCHASTIC)}: held at a value when all {seeds} seeds hold; seed "
            f"{scenario.simulation.seed} first, the other {seeds - FIRST_SEEDS} only when it "
            "holds at some tolerance (one seed held at none decides the point)"
        ),
        "rows": rows,
    }
