"""Scenarios: frozen, validated descriptions of one experiment, loaded from TOML.

A scenario file has one table per section below. ``base = "NAME"`` at the top makes a file a
variant of another built-in scenario: its tables are merged key by key over the base. Unknown
or ill-typed keys are errors that name the key and the file; cross-field checks (sizes, the
delay grid, the spanning tree of Lemma A1) name the keys involved.
"""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import math
import os
import re
import tomllib
import types
import typing
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
from wingman.aircraft.atmosphere import eas_mps, tas_mps
from wingman.aircraft.config import AircraftConfig
from wingman.aircraft.wind import SteadyWind
from wingman.controllers.delay import delay_steps
from wingman.controllers.laws import LawError, LawSetup, build_law
from wingman.controllers.model import LeaderReference, leader_reference
from wingman.controllers.topology import CouplingForm, Topology, TopologyError
from wingman.validation.loop import formations

Vec3 = tuple[float, float, float]

# Resource caps, checked before any run (each error message states its cap).
MAX_FILE_BYTES = 1_000_000  # a scenario, aircraft, spec or bounds file
MAX_SAMPLES = 1_000_000  # samples of one run: horizon x rate + 1
MAX_FOLLOWER_SAMPLES = 4_000_000  # samples x followers of one recorded run (about 0.5 GB)
MAX_FOLLOWERS = 256
MAX_DELAY_STEPS = 100_000  # the delay line keeps this many messages per link
MAX_BASE_DEPTH = 32  # scenarios a chain of ``base`` may pass through
# Physical ranges (inclusive): numbers outside them are typos, not experiments.
MAX_POSITION_M = 1.0e6
MAX_SPEED_MPS = 400.0
MAX_GAIN = 1.0e4
MAX_DELAY_S = 600.0
MAX_GUST_MPS = 100.0
MAX_WIND_MPS = 60.0
LAW_TIMEOUT_S = 60.0  # default budget of a law's code per simulation (built-ins: about 0.2 s)


@dataclass(frozen=True)
class Range:
    """The values a scalar key may take: ``[lo, hi]``, either end open, with its unit."""

    lo: float
    hi: float
    unit: str = ""
    open_lo: bool = False
    open_hi: bool = False

    def holds(self, value: float) -> bool:
        """Whether ``value`` lies in the range."""
        above = value > self.lo if self.open_lo else value >= self.lo
        below = value < self.hi if self.open_hi else value <= self.hi
        return above and below

    def text(self) -> str:
        """``(0, 86400] s`` style."""
        left, right = "(" if self.open_lo else "[", ")" if self.open_hi else "]"
        return f"{left}{self.lo:g}, {self.hi:g}{right}{' ' + self.unit if self.unit else ''}"


def ranged(default: float, lo: float, hi: float, unit: str = "", **ends: bool) -> Any:
    """A scenario key with its range, declared once.

    The door checks it (:func:`_check`), the JSON Schema states it
    (:func:`validation.loop.schema.json_schema`). ``ends``: ``open_lo``, ``open_hi``.
    """
    return field(default=default, metadata={"range": Range(lo, hi, unit, **ends)})


class ScenarioError(ValueError):
    """A scenario that cannot be loaded or run; the message names the file and key."""


@dataclass(frozen=True)
class SimulationSpec:
    """Time grid: horizon and control rate (control period ``1 / rate_hz``), master seed."""

    horizon_s: float = ranged(60.0, 0, 86_400, "s", open_lo=True)
    rate_hz: int = ranged(60, 1, 1000, "Hz")
    seed: int = 0


@dataclass(frozen=True)
class ManoeuvreSpec:
    """One leader manoeuvre (:func:`controllers.model.leader_reference`), from ``start_s``.

    ``kind`` ``turn`` at ``turn_rate_deg_s`` (positive to the left), ``climb`` at
    ``climb_rate_mps`` (negative: a descent) or ``speed``, a change of ``speed_change_mps``;
    the rate rises and falls over ``ramp_s`` at each end of ``duration_s``.
    """

    kind: Literal["turn", "climb", "speed"]
    start_s: float
    duration_s: float
    turn_rate_deg_s: float = 0.0
    climb_rate_mps: float = 0.0
    speed_change_mps: float = 0.0
    ramp_s: float = 2.0

    def value(self) -> float:
        """The manoeuvre's rate: deg/s (turn), m/s (climb) or its speed change in m/s."""
        return getattr(self, MANOEUVRE_KEYS[self.kind])


MANOEUVRE_KEYS = {"turn": "turn_rate_deg_s", "climb": "climb_rate_mps", "speed": "speed_change_mps"}
MANOEUVRE_RANGE = {"turn": 30.0, "climb": 30.0, "speed": 50.0}  # largest |value|


@dataclass(frozen=True)
class LeaderSpec:
    """Leader UAV0 initial state (Table 3); it flies ``x_0' = A x_0`` (constant velocity).

    ``manoeuvres`` (``[[leader.manoeuvres]]``) make it turn, climb or change speed: the plants
    fly :func:`controllers.model.leader_reference` instead. ``reference`` says what its
    velocity is relative to: ``ground`` (the paper: a constant inertial velocity, whatever the
    wind) or ``air`` (a constant airspeed and heading: ``velocity_mps`` through the air, the
    ground track drifting with the steady wind of ``[wind]``).
    """

    position_m: Vec3
    velocity_mps: Vec3
    manoeuvres: tuple[ManoeuvreSpec, ...] = ()
    reference: Literal["ground", "air"] = "ground"


@dataclass(frozen=True)
class WindSpec:
    """Steady horizontal wind (:class:`aircraft.wind.SteadyWind`): speed, direction, profile.

    ``from_deg`` is meteorological (the direction it blows from, clockwise from north);
    ``speed_mps`` holds at ``reference_height_m`` above ground and follows ``profile``
    (``uniform``, ``power`` with ``exponent``, ``log`` with ``roughness_m``) with the height,
    taken as each aircraft's ``z`` (the scenario's altitudes are heights above ground). Every
    plant flies it: the ideal model as a wind that carries the vehicles, the point mass and
    JSBSim through the air-relative velocity.
    """

    speed_mps: float = ranged(0.0, 0, MAX_WIND_MPS, "m/s")
    from_deg: float = ranged(270.0, 0, 360, "deg")
    profile: Literal["uniform", "power", "log"] = "uniform"
    reference_height_m: float = ranged(10.0, 0, 20_000, "m", open_lo=True)
    exponent: float = ranged(1.0 / 7.0, 0, 1)
    roughness_m: float = ranged(0.03, 0, 10, "m", open_lo=True)

    def steady(self) -> SteadyWind:
        """The wind as the plants take it."""
        return SteadyWind(
            self.speed_mps,
            self.from_deg,
            self.profile,
            self.reference_height_m,
            self.exponent,
            self.roughness_m,
        )


@dataclass(frozen=True)
class LoadingFactorSpec:
    """The aircraft's mass as a factor on the ``[loading]`` of its aircraft file (1: as stated)."""

    mass_factor: float = ranged(1.0, 0.5, 1.5)


@dataclass(frozen=True)
class FormationSpec:
    """Desired offsets ``f_i`` (Table 2) and follower initial states (Table 3)."""

    offsets_m: tuple[Vec3, ...]
    initial_position_m: tuple[Vec3, ...]
    initial_velocity_mps: tuple[Vec3, ...] = ()
    aircraft: tuple[str, ...] = ()  # a mixed fleet on JSBSim: one airframe per UAV, leader first


@dataclass(frozen=True)
class GraphSpec:
    """One graph of a switching schedule, in effect from ``start_s`` to the next one's start."""

    start_s: float
    adjacency: tuple[tuple[float, ...], ...]
    pinning: tuple[float, ...]


@dataclass(frozen=True)
class TopologySpec:
    """Lambda (leader first, row = receiver) and the pinning ``g_i`` of the followers.

    ``schedule`` switches the graph (``[[topology.schedule]]`` with start times; the base graph
    holds before the first); it may change the follower links and the pinning, not the links
    from the leader. The law's link weights are those of the union of all the graphs.
    """

    adjacency: tuple[tuple[float, ...], ...]
    pinning: tuple[float, ...]
    schedule: tuple[GraphSpec, ...] = ()


@dataclass(frozen=True)
class NetworkSpec:
    """The communication network (:mod:`controllers.network`); the defaults are the paper's.

    ``broadcast_period_s`` (0: every control period), ``jitter_s`` (each message's latency
    gets an extra uniform ``[0, jitter_s]``), ``loss`` per link and message (``bernoulli`` with
    ``loss_probability``; ``gilbert_elliott`` with ``ge_*``), ``timeout_s`` (a neighbour silent
    for longer is dropped; 0: never), ``link_failure`` (``[P(up -> down), P(down -> up)]`` per
    link and control period), and ``observer_messages``: ``instant`` (the paper: observers
    exchange estimates without delay) or ``delayed`` (through the same latencies and losses).
    """

    broadcast_period_s: float = ranged(0.0, 0, MAX_DELAY_S, "s")
    jitter_s: float = ranged(0.0, 0, MAX_DELAY_S, "s")
    loss: Literal["none", "bernoulli", "gilbert_elliott"] = "none"
    loss_probability: float = ranged(0.0, 0, 1)
    ge_good_to_bad: float = ranged(0.0, 0, 1)
    ge_bad_to_good: float = ranged(1.0, 0, 1)
    ge_loss_good: float = ranged(0.0, 0, 1)
    ge_loss_bad: float = ranged(1.0, 0, 1)
    timeout_s: float = ranged(0.0, 0, MAX_DELAY_S, "s")
    link_failure: tuple[float, ...] = ()
    observer_messages: Literal["instant", "delayed"] = "instant"

    def is_ideal(self) -> bool:
        """Whether this is the paper's network (every message, every step, one delay)."""
        return self == NetworkSpec()


@dataclass(frozen=True)
class NavigationSpec:
    """Navigation errors of each follower's own state (:mod:`validation.loop.navigation`).

    1-sigma per ENU axis of a bias constant over a run and of Gauss-Markov noise with
    ``correlation_s`` (0: white); all zero (the default) is the paper's exact own state.
    """

    position_noise_m: tuple[float, ...] = (0.0, 0.0, 0.0)
    velocity_noise_mps: tuple[float, ...] = (0.0, 0.0, 0.0)
    position_bias_m: tuple[float, ...] = (0.0, 0.0, 0.0)
    velocity_bias_mps: tuple[float, ...] = (0.0, 0.0, 0.0)
    correlation_s: float = ranged(0.0, 0, 86_400, "s")

    def is_exact(self) -> bool:
        """Whether every follower knows its own state exactly (the paper)."""
        return self == NavigationSpec()


@dataclass(frozen=True)
class ObserverSpec:
    """Leader-state observer (Eq. 5-7): scalar gain or Appendix B LQR, and its start."""

    design: Literal["scalar", "lqr"] = "scalar"
    gain: float = ranged(10.0, 0, MAX_GAIN)
    init: Literal["leader", "zero"] = "leader"
    lqr_q_position: float = ranged(1.0, 0, 1e6, open_lo=True)
    lqr_q_velocity: float = ranged(1.0, 0, 1e6, open_lo=True)
    lqr_r: float = ranged(1.0, 0, 1e6, open_lo=True)
    lqr_c_factor: float = ranged(1.0, 0, 1e6, open_lo=True)
    leader_model: Literal["constant_velocity", "manoeuvre"] = "constant_velocity"


@dataclass(frozen=True)
class ControllerSpec:
    """Formation law (Eq. 9, 11): ``F`` blocks, ``K_i^u``, coupling gain and form, variant."""

    feedback_gains: tuple[float, ...]
    position_gain: float = ranged(0.02, -MAX_GAIN, MAX_GAIN)
    velocity_gain: float = ranged(0.1, -MAX_GAIN, MAX_GAIN)
    coupling_gain: float = ranged(0.3, -MAX_GAIN, MAX_GAIN)
    coupling_form: CouplingForm = "plus_laplacian"
    law: str = "delay_aware"  # built-in, registered in wingman.laws, or package.module:factory
    params: dict = field(default_factory=dict)  # the law's own parameters, checked by the law
    # the law's code over one simulation, at most
    law_timeout_s: float = ranged(LAW_TIMEOUT_S, 0, 86_400, "s", open_lo=True)


@dataclass(frozen=True)
class DelaySpec:
    """Communication delay (Sec. 5.2-5.3): none, fixed ``tau_s`` or random in a range."""

    kind: Literal["none", "fixed", "random"] = "fixed"
    tau_s: float = ranged(0.2, 0, MAX_DELAY_S, "s")
    min_s: float = ranged(0.15, 0, MAX_DELAY_S, "s")
    max_s: float = ranged(0.25, 0, MAX_DELAY_S, "s")
    period_s: float = ranged(0.5, 0, MAX_DELAY_S, "s")
    prehistory: Literal["none", "initial"] = "none"
    link_extra_s: tuple[tuple[float, ...], ...] = ()  # per link (receiver, sender), added


@dataclass(frozen=True)
class GustSpec:
    """1-cosine gust of Sec. 5.3, ``d(t) = (1/2) d_max (1 - cos(2 pi (t - t_g) / T))``.

    The peak is ``vector_mps`` (ENU, the paper's ``[15, 10, 8]``), or ``amplitude_mps`` along
    ``direction``; zero means no gust. ``model`` says how the ideal model reads it: ``wind``,
    a wind that carries the vehicle (position rate and measured velocity get ``d``, the command
    acts on the air-relative velocity: the zero-inertia limit of an aircraft), or
    ``velocity_disturbance``, the paper's ``d_nu`` added to the velocity dynamics,
    ``v' = u + d`` (numerically in m/s^2). JSBSim and the point mass always fly it as a wind.
    With ``front_speed_mps > 0`` the gust is a front that moves along its direction at that
    speed, reaching the leader's starting point at ``start_s``; each aircraft is hit when the
    front reaches it.
    """

    amplitude_mps: float = ranged(0.0, -MAX_GUST_MPS, MAX_GUST_MPS, "m/s")
    direction: Vec3 = (1.0, 0.0, 0.0)
    vector_mps: tuple[float, ...] = ()
    start_s: float = ranged(5.0, 0, 86_400, "s")
    duration_s: float = ranged(5.0, 0, 3600, "s", open_lo=True)
    apply_to_leader: bool = False
    model: Literal["wind", "velocity_disturbance"] = "wind"
    front_speed_mps: float = ranged(0.0, 0, MAX_GUST_MPS, "m/s")

    def peak_vector_mps(self) -> np.ndarray:
        """``(3,)`` peak of the gust (ENU, m/s); zero when there is no gust."""
        if self.vector_mps:
            return np.array(self.vector_mps, dtype=float)
        d = np.array(self.direction, dtype=float)
        norm = np.linalg.norm(d)
        return self.amplitude_mps * d / norm if norm > 0 else np.zeros(3)


@dataclass(frozen=True)
class TurbulenceSpec:
    """Dryden turbulence for JSBSim runs (the ideal model has no equivalent and ignores it)."""

    kind: Literal["none", "milspec", "tustin"] = "none"
    severity: int = ranged(3, 1, 7)
    wind_20ft_mps: float = ranged(7.7, 0, 50, "m/s")


@dataclass(frozen=True)
class MetricsSpec:
    """Bands for settling time and observer convergence, as fractions of the initial error."""

    settling_fraction: float = ranged(0.02, 0, 1, open_lo=True, open_hi=True)
    observer_fraction: float = ranged(0.01, 0, 1, open_lo=True, open_hi=True)


@dataclass(frozen=True)
class SafetySpec:
    """Separation and wake metrics: the reference span and the wake zone, in spans.

    The wake zone of an aircraft is the box behind it along its velocity, up to
    ``wake_length_spans`` back, within ``wake_lateral_spans`` to either side and from
    ``wake_below_spans`` below to ``wake_above_spans`` above (wakes sink). ``span_m`` is used
    for the ideal model; a JSBSim or point-mass run uses its aircraft's span.
    """

    span_m: float = ranged(11.0, 0, 1e3, open_lo=True)  # a C172's span
    wake_length_spans: float = ranged(20.0, 0, 1e3, open_lo=True)
    wake_lateral_spans: float = ranged(1.0, 0, 1e3, open_lo=True)
    wake_below_spans: float = ranged(1.0, 0, 1e3, open_lo=True)
    wake_above_spans: float = ranged(0.5, 0, 1e3, open_lo=True)


@dataclass(frozen=True)
class CriterionSpec:
    """The "held" criterion of :mod:`validation.loop.criterion`, and how long a run may go on.

    A run is judged at the end of ``simulation.horizon_s``; one whose verdict is not yet clear
    (above the tolerance and still converging) goes on, judged every half window, until
    ``cap_s``. The metrics of the paper (IAE, ITAE, final error) stay those of the horizon.
    """

    # 10 % of a C172's 11.0 m span: the close-formation benefit is lost
    tolerance_m: float = ranged(1.1, 0, 1e4, "m", open_lo=True)
    # late window of the growth-rate fit and of the residual (8 blocks of 2 samples or more)
    window_s: float = ranged(20.0, 2.0, 86_400, "s")
    # envelope rates whose interval lies within +- this are flat (a doubling in 23 min); below
    # the ideal loop's +0.0013 1/s one step past its sampled margin, so that one is not flat
    growth_tol_per_s: float = ranged(0.0005, 0, 1, "1/s")
    confidence: float = ranged(0.9, 0.5, 0.999)  # two-sided level of the growth rate's interval
    # growth and flatness are judged on the envelope + this: an error floor smaller than it (a
    # trim drifting with fuel burn) is not resolved; at most the smallest tolerance read, 0.25x
    floor_m: float = ranged(0.25, 0, 1e4, "m")
    # the longest a run goes on (at least the horizon)
    cap_s: float = ranged(180.0, 0, 86_400, "s", open_lo=True)


@dataclass(frozen=True)
class Scenario:
    """One experiment: every parameter of a run, nothing else (no state, no plant)."""

    name: str
    leader: LeaderSpec
    formation: FormationSpec
    topology: TopologySpec
    controller: ControllerSpec
    description: str = ""
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    observer: ObserverSpec = field(default_factory=ObserverSpec)
    delay: DelaySpec = field(default_factory=DelaySpec)
    gust: GustSpec = field(default_factory=GustSpec)
    turbulence: TurbulenceSpec = field(default_factory=TurbulenceSpec)
    metrics: MetricsSpec = field(default_factory=MetricsSpec)
    criterion: CriterionSpec = field(default_factory=CriterionSpec)
    safety: SafetySpec = field(default_factory=SafetySpec)
    network: NetworkSpec = field(default_factory=NetworkSpec)
    navigation: NavigationSpec = field(default_factory=NavigationSpec)
    wind: WindSpec = field(default_factory=WindSpec)
    loading: LoadingFactorSpec = field(default_factory=LoadingFactorSpec)

    @property
    def n_followers(self) -> int:
        """Number of followers N."""
        return len(self.formation.offsets_m)

    @property
    def dt_s(self) -> float:
        """Control period in s."""
        return 1.0 / self.simulation.rate_hz

    @property
    def n_steps(self) -> int:
        """Number of control steps over the horizon."""
        return round(self.simulation.horizon_s * self.simulation.rate_hz)

    @property
    def max_steps(self) -> int:
        """Control steps up to the criterion's cap: the longest a run may go on."""
        cap = max(self.criterion.cap_s, self.simulation.horizon_s)
        return round(cap * self.simulation.rate_hz)

    def law_setup(self, n_runs: int, limits: dict | None = None) -> LawSetup:
        """What this scenario's law is built with (:class:`controllers.laws.LawSetup`)."""
        c = self.controller
        return LawSetup(
            self.build_topology(),
            np.array(c.feedback_gains, dtype=float),
            c.position_gain,
            c.velocity_gain,
            c.coupling_gain,
            c.coupling_form,
            self.offsets(),
            self.dt_s,
            n_runs,
            dict(c.params),
            limits,
        )

    def build_topology(self) -> Topology:
        """The :class:`~controllers.topology.Topology` the law is built on.

        Without a schedule, the scenario's graph; with one, the union of all its graphs
        (largest weight per link), whose links the network then switches on and off.
        """
        adj = np.array(self.topology.adjacency, dtype=float)
        pin = np.array(self.topology.pinning, dtype=float)
        for g in self.topology.schedule:
            adj = np.maximum(adj, np.array(g.adjacency, dtype=float))
            pin = np.maximum(pin, np.array(g.pinning, dtype=float))
        return Topology(adj, pin)

    def graphs(self) -> list[tuple[float, Topology]]:
        """``(start_s, Topology)`` of every graph in effect, the base graph first at 0 s."""
        base = Topology(np.array(self.topology.adjacency), np.array(self.topology.pinning))
        return [(0.0, base)] + [
            (g.start_s, Topology(np.array(g.adjacency), np.array(g.pinning)))
            for g in self.topology.schedule
        ]

    def offsets(self) -> np.ndarray:
        """``(N, 6)`` desired relative states ``f_i`` (positions of Table 2, zero velocity)."""
        f = np.zeros((self.n_followers, 6))
        f[:, :3] = np.array(self.formation.offsets_m)
        return f

    def leader_initial(self) -> np.ndarray:
        """``(6,)`` leader initial state (inertial: on an ``air`` reference, plus the wind)."""
        x = np.array([*self.leader.position_m, *self.leader.velocity_mps], dtype=float)
        if self.leader.reference == "air":
            x[3:] += self.wind.steady().at(x[2])
        return x

    def leader_reference(self) -> LeaderReference:
        """The leader's reference on the control grid up to the cap, with its manoeuvres.

        On an ``air`` reference the manoeuvres are flown through the air mass and the steady
        wind at the reference's height carries the path: ``v = v_air + w(z)``, ``p`` its
        integral.
        """
        plan = tuple(
            (m.kind, m.start_s, m.duration_s, m.value(), m.ramp_s) for m in self.leader.manoeuvres
        )
        x_air = np.array([*self.leader.position_m, *self.leader.velocity_mps], dtype=float)
        if self.leader.reference == "ground" or self.wind.steady().calm:
            return leader_reference(self.leader_initial(), self.dt_s, self.max_steps, plan)
        air = leader_reference(x_air, self.dt_s, self.max_steps, plan)
        w = self.wind.steady().at(air.states[:, 2])
        drift = np.zeros_like(w)
        drift[1:] = np.cumsum(0.5 * self.dt_s * (w[1:] + w[:-1]), axis=0)
        states = air.states.copy()
        states[:, :3] += drift
        states[:, 3:] += w
        accel = air.accel_mps2 + np.gradient(w, self.dt_s, axis=0)
        return LeaderReference(self.dt_s, states, accel)

    def followers_initial(self) -> np.ndarray:
        """``(N, 6)`` follower initial states (velocity defaults to the leader's, inertial)."""
        x = np.zeros((self.n_followers, 6))
        x[:, :3] = np.array(self.formation.initial_position_m)
        vel = self.formation.initial_velocity_mps
        x[:, 3:] = np.array(vel) if vel else self.leader_initial()[3:]
        return x

    def nominal_tau_s(self) -> float:
        """Delay used by the stability analysis: fixed tau, the range's upper end, or 0.

        Per-link extras add their largest value (the analysis assumes one delay for all links).
        """
        base = {"none": 0.0, "fixed": self.delay.tau_s, "random": self.delay.max_s}
        extra = max((max(row) for row in self.delay.link_extra_s), default=0.0)
        return base[self.delay.kind] + extra


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if _optional(tp) is not None:
        return _type_name(_optional(tp))
    if origin is dict:
        return f"a table (of {_type_name(typing.get_args(tp)[1])} each)"
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_type_name(args[0])}"
        return f"a list of {len(args)} {_type_name(args[0])}"
    return {
        float: "a number",
        int: "an integer",
        bool: "true or false",
        str: "a string",
        dict: "a table",
    }.get(tp, str(tp))


def _optional(tp: Any) -> Any:
    """``T`` of an annotation ``T | None`` (a key that may be left out), else None."""
    args = typing.get_args(tp)
    if isinstance(tp, types.UnionType) and len(args) == 2 and type(None) in args:
        return next(a for a in args if a is not type(None))
    return None


def _convert(value: Any, tp: Any, key: str, where: str) -> Any:
    """Check ``value`` against the annotation ``tp`` and convert it (lists become tuples).

    Annotations: the scalars, ``Literal``, fixed and variable tuples, dataclasses (tables),
    ``dict`` (any table) and ``dict[str, T]`` (a table of ``T``), ``T | None`` (``T`` when
    given; TOML and JSON files leave such a key out).
    """
    bad = ScenarioError(f"{where}: {key}: expected {_type_name(tp)}, got {value!r}")
    origin = typing.get_origin(tp)
    if _optional(tp) is not None:
        return None if value is None else _convert(value, _optional(tp), key, where)
    if origin is dict:
        if not isinstance(value, dict):
            raise ScenarioError(f"{where}: [{key}] must be {_type_name(tp)}, got {value!r}")
        item = typing.get_args(tp)[1]
        return {str(k): _convert(v, item, f"{key}.{k}", where) for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ScenarioError(f"{where}: [{key}] must be a table, got {value!r}")
        return _build(tp, value, key, where)
    if origin is Literal:
        if value not in typing.get_args(tp):
            raise bad
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise bad
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{key}[{i}]", where) for i, v in enumerate(value))
        if len(value) != len(args):
            raise bad
        return tuple(
            _convert(v, a, f"{key}[{i}]", where)
            for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if tp is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad
        if not math.isfinite(value):
            raise ScenarioError(f"{where}: {key}: must be finite, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise bad
        return value
    if tp is dict:
        if not isinstance(value, dict):
            raise ScenarioError(f"{where}: [{key}] must be a table, got {value!r}")
        return dict(value)
    raise TypeError(f"unsupported annotation {tp!r}")  # pragma: no cover - programming error


def typed(cls: type, table: Any, where: str, section: str = "") -> Any:
    """Build the dataclass ``cls`` from a table read from a file, every key checked.

    The one way Wingman types what it reads (scenarios, aircraft, bounds, baselines, Monte
    Carlo manifests): an unknown key, a missing one, a wrong type or a number that is not
    finite is a :class:`ScenarioError` naming ``where`` and the key.
    """
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: {section or 'the file'} must be a table, got {table!r}")
    return _build(cls, table, section, where)


def did_you_mean(word: str, choices: Any) -> str:
    """``"; did you mean X?"`` for the closest of ``choices`` (difflib), else ``""``."""
    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.6)
    return f"; did you mean {close[0]}?" if close else ""


def _build(cls: type, table: dict[str, Any], section: str, where: str) -> Any:
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    prefix = f"{section}." if section else ""
    for key in table:
        if key not in fields:
            raise ScenarioError(
                f"{where}: unknown key {prefix}{key}{did_you_mean(key, fields)} "
                f"(known: {', '.join(sorted(fields))})"
            )
    kwargs = {}
    for name, f in fields.items():
        if name in table:
            kwargs[name] = _convert(table[name], hints[name], f"{prefix}{name}", where)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ScenarioError(f"{where}: missing key {prefix}{name}")
    return cls(**kwargs)


def ranged_keys(s: Scenario) -> list[tuple[str, Range, float]]:
    """Every key declared with a range (:func:`ranged`): ``(section.key, range, value)``."""
    out = []
    for section in dataclasses.fields(Scenario):
        spec = getattr(s, section.name)
        if dataclasses.is_dataclass(spec):
            for f in dataclasses.fields(spec):
                if "range" in f.metadata:
                    out.append(
                        (f"{section.name}.{f.name}", f.metadata["range"], getattr(spec, f.name))
                    )
    return out


def _check(s: Scenario, where: str) -> None:
    """Cross-field checks, ranges and resource caps; each error names the key(s) involved."""

    def fail(msg: str) -> None:
        raise ScenarioError(f"{where}: {msg}")

    def within(key: str, value: float, lo: float, hi: float, unit: str = "", open_lo=False):
        allowed = Range(lo, hi, unit, open_lo)
        if not allowed.holds(value):
            fail(f"{key} must be in {allowed.text()}, got {value!r}")

    def each(key: str, rows, bound: float, unit: str) -> None:
        for i, row in enumerate(rows):
            for j, value in enumerate(row if isinstance(row, tuple) else (row,)):
                if abs(value) > bound:
                    at = f"[{i}][{j}]" if isinstance(row, tuple) else f"[{i}]"
                    fail(
                        f"{key}{at} must be within +-{bound:g}{' ' + unit if unit else ''}, "
                        f"got {value!r}"
                    )

    for key, allowed, value in ranged_keys(s):
        if not allowed.holds(value):
            fail(f"{key} must be in {allowed.text()}, got {value!r}")
    sim, d, n = s.simulation, s.delay, s.n_followers
    if not 0 <= sim.seed < 2**63:
        fail(f"simulation.seed must be an integer in [0, 2**63), got {sim.seed}")
    if sim.horizon_s * sim.rate_hz < 1 - 1e-9:
        fail(
            f"simulation.horizon_s = {sim.horizon_s} s is shorter than one control period "
            f"(1/{sim.rate_hz} s)"
        )
    if s.max_steps + 1 > MAX_SAMPLES:
        fail(
            f"max(simulation.horizon_s, criterion.cap_s) x simulation.rate_hz gives "
            f"{s.max_steps + 1} samples, more than the cap of {MAX_SAMPLES}"
        )
    if n < 1:
        fail("formation.offsets_m needs at least one follower")
    if n > MAX_FOLLOWERS:
        fail(f"formation.offsets_m has {n} followers, more than the cap of {MAX_FOLLOWERS}")
    if (s.max_steps + 1) * n > MAX_FOLLOWER_SAMPLES:
        fail(
            f"{s.max_steps + 1} samples x {n} followers exceeds the cap of "
            f"{MAX_FOLLOWER_SAMPLES} follower samples per run: shorten the horizon or the rate"
        )
    each("leader.position_m", [s.leader.position_m], MAX_POSITION_M, "m")
    each("leader.velocity_mps", [s.leader.velocity_mps], MAX_SPEED_MPS, "m/s")
    for key in ("initial_position_m", "initial_velocity_mps"):
        got = len(getattr(s.formation, key))
        if got != n and not (key == "initial_velocity_mps" and got == 0):
            fail(f"formation.{key} has {got} rows, formation.offsets_m has {n}")
    each("formation.offsets_m", s.formation.offsets_m, MAX_POSITION_M, "m")
    fleet = s.formation.aircraft
    if fleet and len(fleet) != n + 1:
        fail(f"formation.aircraft needs {n + 1} airframes (the leader first), got {len(fleet)}")
    for i, name in enumerate(fleet):  # on every plant: a typo must not pass on the ideal model
        try:
            load_aircraft(name)
        except ScenarioError as exc:
            fail(f"formation.aircraft[{i}]: {exc}")
    each("formation.initial_position_m", s.formation.initial_position_m, MAX_POSITION_M, "m")
    each("formation.initial_velocity_mps", s.formation.initial_velocity_mps, MAX_SPEED_MPS, "m/s")
    c = s.controller
    if len(c.feedback_gains) != n:
        fail(f"controller.feedback_gains has {len(c.feedback_gains)} values, need {n}")
    each("controller.feedback_gains", c.feedback_gains, MAX_GAIN, "")
    o = s.observer
    adj = s.topology.adjacency
    if any(len(row) != len(adj) for row in adj):
        fail("topology.adjacency must be square")
    if len(adj) != n + 1:
        fail(
            f"topology.adjacency must be {n + 1}x{n + 1} (leader + {n} followers), "
            f"got {len(adj)} rows"
        )
    if len(s.topology.pinning) != n:
        fail(f"topology.pinning has {len(s.topology.pinning)} values, need {n}")
    for key, rows in (("adjacency", adj), ("pinning", s.topology.pinning)):
        if any(
            v < 0 or v > 1e3 for row in rows for v in (row if isinstance(row, tuple) else [row])
        ):
            fail(f"topology.{key} entries must be in [0, 1000]")
    try:
        if d.kind == "fixed":
            delay_steps(d.tau_s, sim.rate_hz)
        if d.kind == "random":
            if d.min_s > d.max_s:
                fail(f"delay.min_s ({d.min_s}) exceeds delay.max_s ({d.max_s})")
            if delay_steps(d.period_s, sim.rate_hz) == 0:
                fail("delay.period_s must be at least one control period")
        extra = d.link_extra_s
        if extra:
            if len(extra) != n or any(len(row) != n for row in extra):
                fail(f"delay.link_extra_s must be {n}x{n} (receiver x sender followers)")
            for row in extra:
                for value in row:
                    within("delay.link_extra_s", value, 0, MAX_DELAY_S, "s")
                    delay_steps(value, sim.rate_hz)
    except ValueError as exc:
        fail(f"delay: {exc}")
    if round(s.nominal_tau_s() * sim.rate_hz) > MAX_DELAY_STEPS:
        fail(
            f"the delay of {s.nominal_tau_s():g} s is {round(s.nominal_tau_s() * sim.rate_hz)} "
            f"control steps, more than the cap of {MAX_DELAY_STEPS}"
        )
    g = s.gust
    each("gust.direction", [g.direction], MAX_POSITION_M, "")
    if g.amplitude_mps != 0 and not any(g.direction):
        fail("gust.direction must be a non-zero vector")
    if g.vector_mps:
        if len(g.vector_mps) != 3:
            fail(f"gust.vector_mps must have 3 components (ENU), got {len(g.vector_mps)}")
        each("gust.vector_mps", [g.vector_mps], MAX_GUST_MPS, "m/s")
        if g.amplitude_mps != 0:
            fail("give either gust.vector_mps or gust.amplitude_mps with gust.direction, not both")
    starts = [g.start_s for g in s.topology.schedule]
    if any(b <= a for a, b in itertools.pairwise(starts)) or any(t < 0 for t in starts):
        fail("topology.schedule: start_s must be non-negative and strictly increasing")
    for i, g in enumerate(s.topology.schedule):
        where_g = f"topology.schedule[{i}]"
        try:
            delay_steps(g.start_s, sim.rate_hz)
        except ValueError:
            grid = f"1/{sim.rate_hz} s"
            fail(f"{where_g}.start_s = {g.start_s} s is not on the control grid ({grid})")
        if len(g.adjacency) != n + 1 or any(len(row) != n + 1 for row in g.adjacency):
            fail(f"{where_g}.adjacency must be {n + 1}x{n + 1}")
        if len(g.pinning) != n:
            fail(f"{where_g}.pinning has {len(g.pinning)} values, need {n}")
    try:
        s.build_topology().require_spanning_tree()
    except TopologyError as exc:
        fail(f"topology: {exc}")
    for i, g in enumerate(s.topology.schedule):
        where_g = f"topology.schedule[{i}]"
        try:
            Topology(np.array(g.adjacency), np.array(g.pinning))
        except TopologyError as exc:
            fail(f"{where_g}: {exc}")
        if [row[0] for row in g.adjacency[1:]] != [row[0] for row in adj[1:]]:
            fail(
                f"{where_g}: the links from the leader (column 0) must stay those of "
                "topology.adjacency"
            )
    _check_manoeuvres(s, fail, within)
    net = s.network
    for key in ("broadcast_period_s", "jitter_s", "timeout_s"):
        try:
            delay_steps(getattr(net, key), sim.rate_hz)
        except ValueError as exc:
            fail(f"network.{key}: {exc}")
    if net.link_failure and (
        len(net.link_failure) != 2 or not all(0 <= p <= 1 for p in net.link_failure)
    ):
        fail("network.link_failure must be [P(up -> down), P(down -> up)], each in [0, 1]")
    if net.loss != "bernoulli" and net.loss_probability != 0:
        fail('network.loss_probability is for loss = "bernoulli"')
    if net.loss == "gilbert_elliott" and net.ge_bad_to_good == 0:
        fail("network.ge_bad_to_good must be > 0 (else a bad spell never ends)")
    nav = s.navigation
    for key, hi, unit in (
        ("position_noise_m", 100.0, "m"),
        ("velocity_noise_mps", 10.0, "m/s"),
        ("position_bias_m", 100.0, "m"),
        ("velocity_bias_mps", 10.0, "m/s"),
    ):
        values = getattr(nav, key)
        if len(values) != 3:
            fail(f"navigation.{key} needs 3 values (east, north, up), got {len(values)}")
        for axis, value in zip("enu", values, strict=True):
            within(f"navigation.{key} ({axis})", value, 0, hi, unit)
    wind = s.wind
    if wind.profile == "log" and wind.roughness_m >= wind.reference_height_m:
        fail("wind.roughness_m must be below wind.reference_height_m (the log law)")
    if o.design == "lqr":  # after the graph's own checks
        _check_lqr(s, fail)
    from wingman.validation.loop.guest import LawGuard  # guest imports this module

    try:
        with LawGuard(f"{where}: controller.law {c.law!r}", c.law_timeout_s) as guard:
            guard.build(lambda: build_law(c.law, s.law_setup(1)))
    except LawError as exc:
        fail(f"controller.law: {exc}")


def _check_lqr(s: Scenario, fail) -> None:
    """The Appendix B design must exist for the weights (the Riccati solve fails for some)."""
    from wingman.controllers.observer import lqr_correction

    o = s.observer
    keys = "observer.lqr_q_position, lqr_q_velocity, lqr_r and lqr_c_factor"
    try:
        adjacency = np.array(s.topology.adjacency, dtype=float)
        topology = Topology(adjacency, np.array(s.topology.pinning, dtype=float))
        gain, _ = lqr_correction(
            topology, o.lqr_q_position, o.lqr_q_velocity, o.lqr_r, o.lqr_c_factor
        )
    except TopologyError:
        return  # the graph's own check names it
    except Exception as exc:  # scipy's and python-control's errors: the weights are the cause
        fail(f"{keys}: the Riccati equation of Appendix B cannot be solved ({type(exc).__name__})")
    if not np.isfinite(gain).all():
        fail(f"{keys}: the Appendix B correction gain is not finite for these weights")


def _check_manoeuvres(s: Scenario, fail, within) -> None:
    """Each leader manoeuvre: its own rate only, in range, and a ramp that fits its duration."""
    speed = math.hypot(*s.leader.velocity_mps[:2])
    for i, m in enumerate(s.leader.manoeuvres):
        key = f"leader.manoeuvres[{i}]"
        within(f"{key}.start_s", m.start_s, 0, 86_400, "s")
        within(f"{key}.ramp_s", m.ramp_s, 0, 600, "s", open_lo=True)
        within(f"{key}.duration_s", m.duration_s, 2 * m.ramp_s, 86_400, "s (at least 2 ramp_s)")
        bound = MANOEUVRE_RANGE[m.kind]
        within(f"{key}.{MANOEUVRE_KEYS[m.kind]}", m.value(), -bound, bound)
        for kind, other in MANOEUVRE_KEYS.items():
            if kind != m.kind and getattr(m, other) != 0:
                fail(f"{key}.{other} is for kind = {kind!r}, this one is {m.kind!r}")
        if m.kind == "speed":
            speed += m.speed_change_mps
            if speed < 0:
                fail(f"{key}: the speed changes take the leader's horizontal speed below zero")


def _builtin(folder) -> list[str]:
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def builtin_aircraft() -> list[str]:
    """Names of the aircraft files shipped in ``aircraft/``."""
    return _builtin(resources.files("wingman.aircraft"))


def builtin_specs() -> list[str]:
    """Names of the Monte Carlo specs shipped in ``validation/montecarlo``."""
    return _builtin(resources.files("wingman.validation") / "montecarlo")


def builtin_names() -> list[str]:
    """Names of the scenarios shipped in ``validation/scenarios``."""
    return _builtin(resources.files("wingman.validation") / "scenarios")


def decode_toml(data: bytes, where: str, kind: str) -> dict[str, Any]:
    """Parse a user's TOML bytes; undecodable or malformed text is a ScenarioError naming it."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{where}: not UTF-8 text (byte {data[exc.start]:#04x} at offset {exc.start}); "
            f"a {kind} file is TOML"
        ) from None
    try:
        return tomllib.loads(text)
    except (ValueError, RecursionError) as exc:  # TOMLDecodeError, a 5000-digit integer, ...
        raise ScenarioError(f"{where}: not valid TOML ({exc})") from None


def is_path(name_or_path: str) -> bool:
    """Whether a command-line name means a file path (ends in .toml or has a separator)."""
    return name_or_path.endswith(".toml") or "/" in name_or_path or os.sep in name_or_path


def read_file_bytes(path: Path, kind: str) -> bytes:
    """The bytes of a user's file, refusing folders, unreadable and oversized files."""
    try:
        if path.is_dir():
            raise ScenarioError(f"{path}: is a folder, not a {kind} file")
        if path.exists() and not path.is_file():
            raise ScenarioError(f"{path}: not a regular file (a {kind} file is TOML text)")
        with path.open("rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
        if len(data) > MAX_FILE_BYTES:
            raise ScenarioError(
                f"{path}: more than the cap of {MAX_FILE_BYTES} bytes for a {kind} file"
            )
        return data
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read {kind} file ({exc.strerror})") from None


def read_toml(name_or_path: str, folder, kind: str) -> tuple[dict[str, Any], str]:
    """Read a built-in TOML of ``folder`` by name, or any TOML file by path.

    Returns the table and the name to use in messages; every problem is a ScenarioError that
    names the file (``kind`` says what was wanted: scenario, aircraft, ...).
    """
    if is_path(name_or_path):
        where = name_or_path
        data = read_file_bytes(Path(name_or_path), kind)
    else:
        names = _builtin(folder)
        if name_or_path not in names:
            raise ScenarioError(
                f"unknown {kind} {name_or_path!r}{did_you_mean(name_or_path, names)}; "
                f"built-in: {', '.join(names)}"
            )
        where = f"{name_or_path}.toml"
        data = (folder / where).read_bytes()
    return decode_toml(data, where, kind), where


def paper_table4() -> dict[str, Any]:
    """Table 4 of the paper (IAE, ITAE per axis, traditional and proposed), from its data file."""
    return tomllib.loads((resources.files("wingman.validation") / "table4.toml").read_text())


def aircraft_path(name: str) -> Path:
    """Path of a built-in aircraft file (``aircraft/NAME.toml``)."""
    return Path(str(resources.files("wingman.aircraft") / f"{name}.toml"))


def _check_aircraft(a: AircraftConfig, where: str) -> None:
    """Physical consistency of an aircraft file; each error names the keys involved."""

    def need(ok: bool, msg: str) -> None:
        if not ok:
            raise ScenarioError(f"{where}: {msg}")

    t, lim, auth, g = a.trim, a.limits, a.authority, a.gains
    need(
        bool(re.fullmatch(r"[A-Za-z0-9_.-]+", a.model)) and not a.model.startswith("."),
        f"model must be a JSBSim aircraft name, got {a.model!r}",
    )
    need(0 < t.speed_mps <= MAX_SPEED_MPS, f"trim.speed_mps must be in (0, {MAX_SPEED_MPS:g}] m/s")
    need(0 < t.altitude_m <= 20_000, "trim.altitude_m must be in (0, 20000] m")
    need(0 <= t.mixture <= 1, "trim.mixture must be in [0, 1]")
    trim_cas = float(eas_mps(t.speed_mps, t.altitude_m))
    need(
        0
        < lim.speed_min_cas_mps
        < trim_cas
        < lim.speed_max_cas_mps
        < lim.vne_cas_mps
        <= MAX_SPEED_MPS,
        "speeds must be ordered 0 < limits.speed_min_cas_mps < the trim's calibrated airspeed < "
        "limits.speed_max_cas_mps < limits.vne_cas_mps "
        f"(got {lim.speed_min_cas_mps}, {trim_cas:.2f}, {lim.speed_max_cas_mps}, "
        f"{lim.vne_cas_mps})",
    )
    st = a.stall
    if st.identified:
        need(
            lim.alpha_max_deg < st.alpha_deg <= 45 and st.cl_max > 0,
            f"limits.alpha_max_deg must be below the stall alpha stall.alpha_deg = {st.alpha_deg}",
        )
        need(
            0 < st.speed_1g_cas_mps < lim.speed_min_cas_mps,
            "the 1-g stall speed stall.speed_1g_cas_mps must lie below limits.speed_min_cas_mps",
        )
    lo = a.loading
    need(
        0 <= lo.mass_kg <= 1e6
        and all(0 <= v <= 1e5 for v in (*lo.payload_kg, *lo.fuel_kg))
        and len(lo.payload_kg) <= 64
        and len(lo.fuel_kg) <= 64,
        "loading: mass_kg, payload_kg and fuel_kg must be non-negative masses (kg)",
    )
    need(
        0 < lim.bank_max_deg < lim.fail_bank_deg <= 90,
        "bank limits must be ordered 0 < limits.bank_max_deg < limits.fail_bank_deg <= 90",
    )
    need(0 < lim.alpha_max_deg <= 45, "limits.alpha_max_deg must be in (0, 45]")
    need(
        0 <= lim.load_factor_min < 1 < lim.load_factor_max < lim.fail_load_factor <= 20,
        "load factors must be ordered 0 <= limits.load_factor_min < 1 < "
        "limits.load_factor_max < limits.fail_load_factor <= 20",
    )
    need(
        0 < lim.climb_max_deg < 90 and 0 < lim.dive_max_deg < 90,
        "limits.climb_max_deg and limits.dive_max_deg must be in (0, 90)",
    )
    need(0 <= lim.floor_agl_m < t.altitude_m, "limits.floor_agl_m must be in [0, trim.altitude_m)")
    need(
        0 < auth.along_track_max_mps2 <= 50 and -50 <= auth.along_track_min_mps2 < 0,
        "authority: along_track_max_mps2 must be in (0, 50] and along_track_min_mps2 in "
        "[-50, 0) m/s^2",
    )
    need(
        all(
            0 < v <= 100
            for v in (auth.lateral_mps2, auth.vertical_up_mps2, auth.vertical_down_mps2)
        ),
        "authority: lateral_mps2, vertical_up_mps2 and vertical_down_mps2 must be in (0, 100]",
    )
    gains = [getattr(g, f.name) for f in dataclasses.fields(g)]
    need(all(abs(v) <= MAX_GAIN for v in gains), f"gains must be within +-{MAX_GAIN:g}")
    need(0 <= g.lag_s <= 60, "gains.lag_s must be in [0, 60] s")
    need(0 <= a.span_m <= 100, "span_m must be in [0, 100] m")
    _check_pointmass(a.pointmass, need)


def _check_pointmass(pm, need) -> None:
    """A ``[pointmass]`` table, when one is given: positive physics, consistent thrust table."""
    if pm.mass_kg == 0 and not pm.thrust_n:
        return  # not identified: the point mass refuses to fly it (wingman identify --write)
    for key, lo, hi in (
        ("mass_kg", 0, 1e6),
        ("wing_area_m2", 0, 1e3),
        ("cl_alpha_per_rad", 0, 20),
        ("cl_alpha_max", 0, 5),
    ):
        value = getattr(pm, key)
        need(lo < value <= hi, f"pointmass.{key} must be in ({lo:g}, {hi:g}], got {value!r}")
    need(
        0 <= pm.cd0 <= 1 and 0 <= pm.k_induced <= 1 and 0 <= pm.k_turn <= 1,
        "pointmass.cd0, k_induced and k_turn: [0, 1]",
    )
    for key in ("tau_thrust_s", "tau_load_s", "tau_bank_s", "delay_thrust_s", "delay_load_s"):
        need(0 <= getattr(pm, key) <= 60, f"pointmass.{key} must be in [0, 60] s")
    need(0 <= pm.delay_bank_s <= 60, "pointmass.delay_bank_s must be in [0, 60] s")
    need(0 <= pm.tau_engine_s <= 60, "pointmass.tau_engine_s must be in [0, 60] s")
    alts = pm.thrust_altitudes_m
    need(
        len(alts) >= 1
        and all(-500 <= h <= 20_000 for h in alts)
        and all(a < b for a, b in itertools.pairwise(alts)),
        "pointmass.thrust_altitudes_m must be altitudes in [-500, 20000] m, strictly increasing",
    )
    speeds, throttles = pm.thrust_speeds_mps, pm.thrust_throttles
    need(
        len(speeds) >= 2 and speeds[0] > 0 and all(a < b for a, b in itertools.pairwise(speeds)),
        "pointmass.thrust_speeds_mps must be at least 2 positive speeds, strictly increasing",
    )
    need(
        len(throttles) >= 2
        and 0 <= throttles[0]
        and throttles[-1] <= 1
        and all(a < b for a, b in itertools.pairwise(throttles)),
        "pointmass.thrust_throttles must be at least 2 values in [0, 1], strictly increasing",
    )
    need(
        len(pm.thrust_n) == len(alts) * len(speeds)
        and all(len(row) == len(throttles) for row in pm.thrust_n),
        f"pointmass.thrust_n must be {len(alts) * len(speeds)} rows (one per altitude and "
        f"speed) of {len(throttles)} values (one per throttle)",
    )
    need(
        all(abs(v) <= 1e6 for row in pm.thrust_n for v in row),
        "pointmass.thrust_n must be within +-1e6 N",
    )


def require_jsbsim_model(config: AircraftConfig) -> None:
    """The aircraft's JSBSim model must be this project's or the wheel's (exit 2 otherwise)."""
    from wingman.aircraft.adapter import model_folder

    root = model_folder(config.model)
    if not (root / f"{config.model}.xml").is_file():
        raise ScenarioError(
            f"{config.name}: JSBSim has no aircraft model {config.model!r} "
            f"(looked in {root.parent})"
        )


def load_aircraft(name_or_path: str) -> AircraftConfig:
    """Load an aircraft TOML (``aircraft/NAME.toml`` or a path) into an :class:`AircraftConfig`.

    Raises
    ------
    ScenarioError
        On an unknown name, unreadable file, unknown / ill-typed key, or limits that are not
        physically ordered (speed band around the trim speed, protection inside failure).
    """
    table, where = read_toml(name_or_path, resources.files("wingman.aircraft"), "aircraft")
    for derived in ("speed_min_mps", "speed_max_mps"):
        if isinstance(table.get("limits"), dict) and derived in table["limits"]:
            raise ScenarioError(
                f"{where}: limits.{derived} is derived (true airspeed at the trim altitude): "
                f"state the calibrated limits.{derived.replace('_mps', '_cas_mps')}"
            )
    config = _build(AircraftConfig, table, "", where)
    _check_aircraft(config, where)
    return with_true_speed_band(config)


def with_true_speed_band(config: AircraftConfig) -> AircraftConfig:
    """The aircraft with its protection band also as true airspeed at the trim altitude (ISA)."""
    lim, h = config.limits, config.trim.altitude_m
    band = dataclasses.replace(
        lim,
        speed_min_mps=round(tas_mps(lim.speed_min_cas_mps, h), 3),
        speed_max_mps=round(tas_mps(lim.speed_max_cas_mps, h), 3),
    )
    return dataclasses.replace(config, limits=band)


def _read_table(name_or_path: str, chain: tuple[str, ...] = ()) -> tuple[dict[str, Any], str]:
    """A scenario's table with its ``base`` chain merged in; a cycle is an error.

    A ``base`` that is a path is read relative to the folder of the file that names it.
    """
    folder = resources.files("wingman.validation") / "scenarios"
    try:
        identity = str(Path(name_or_path).resolve()) if is_path(name_or_path) else name_or_path
    except (OSError, RuntimeError) as exc:  # a loop of symbolic links
        raise ScenarioError(f"{name_or_path}: cannot read scenario file ({exc})") from None
    if identity in chain:
        raise ScenarioError(
            f"{name_or_path}: base includes itself ({' -> '.join([*chain, identity])})"
        )
    if len(chain) >= MAX_BASE_DEPTH:
        raise ScenarioError(f"{name_or_path}: more than {MAX_BASE_DEPTH} bases in a chain")
    table, where = read_toml(name_or_path, folder, "scenario")
    own_name = table.pop("name", Path(name_or_path).stem)
    base = table.pop("base", None)
    if base is not None:
        if not isinstance(base, str) or not base:
            raise ScenarioError(f"{where}: base: expected a scenario name or path, got {base!r}")
        if is_path(base) and is_path(name_or_path) and not Path(base).is_absolute():
            base = str(Path(name_or_path).parent / base)
        try:
            merged, _ = _read_table(base, (*chain, identity))
        except ScenarioError as exc:
            if str(exc).startswith(f"{where}: base"):
                raise
            raise ScenarioError(f"{where}: base = {base!r}: {exc}") from None
        for key, value in table.items():
            if isinstance(value, dict) and isinstance(merged.get(key), dict):
                merged[key] = {**merged[key], **value}
            else:
                merged[key] = value
        table = merged
    table["name"] = own_name
    return table, where


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``section.key=value``; the value is read as TOML, else taken as a bare string."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ScenarioError(f"--set expects section.key=value, got {text!r}")
    if "\n" in raw or "\r" in raw:
        raise ScenarioError(f"--set {key}: the value must be on one line")
    try:
        table = tomllib.loads(f"v = {raw.strip()}")
    except tomllib.TOMLDecodeError:
        return key, raw.strip()
    except (ValueError, RecursionError) as exc:
        raise ScenarioError(f"--set {key}: {exc}") from None
    return key, table["v"]


def merge_overrides(pairs: list[tuple[str, Any]], option: str = "--set") -> dict[str, Any]:
    """Overrides given one by one (``--set``, ``--sweep``) as one table, by one rule.

    A value that is a table for a whole section (``simulation={seed = 1}``) stands for its
    keys (``simulation.seed = 1``), so it merges key by key with the section's other keys and
    with the file's, as a ``base`` file's tables do. A key given twice, directly or inside a
    table, is a conflict: bad input naming it (no silent last-one-wins).

    Raises
    ------
    ScenarioError
        On a key given twice.
    """
    merged: dict[str, Any] = {}
    given: dict[str, str] = {}
    for key, value in pairs:
        leaves = (
            [(f"{key}.{k}", v) for k, v in value.items()]
            if isinstance(value, dict) and "." not in key and _is_section(key)
            else [(key, value)]
        )
        for leaf, v in leaves:
            if leaf in merged:
                raise ScenarioError(
                    f"{option} {key}: {leaf} is already set (by {given[leaf]}); give each key once"
                )
            merged[leaf], given[leaf] = v, f"{option} {key}"
    return merged


def _is_section(key: str) -> bool:
    """Whether ``key`` names a table of the scenario (``simulation``, ``delay``, ...)."""
    field_type = typing.get_type_hints(Scenario).get(key)
    return field_type is not None and dataclasses.is_dataclass(field_type)


def load_scenario(name_or_path: str, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load a built-in scenario by name, or a TOML file by path, applying overrides.

    Parameters
    ----------
    name_or_path : str
        Built-in name (``paper``, ...) or a path ending in ``.toml``.
    overrides : dict, optional
        ``{"section.key": value}`` applied before validation (the CLI's ``--set``).

    Returns
    -------
    Scenario
        The validated, frozen scenario.

    Raises
    ------
    ScenarioError
        On any unreadable file, unknown or ill-typed key, or inconsistent value.
    """
    table, where = _read_table(name_or_path)
    for dotted, value in (overrides or {}).items():
        section, _, key = dotted.rpartition(".")
        target = table.setdefault(section, {}) if section else table
        if not isinstance(target, dict):
            raise ScenarioError(f"--set {dotted}: {section} is not a table")
        if isinstance(value, dict) and isinstance(target.get(key), dict) and _is_section(dotted):
            target[key] = {**target[key], **value}  # a section's table merges key by key
        else:
            target[key] = value

    def fail(msg: str) -> None:
        raise ScenarioError(f"{where}: {msg}")

    table = formations.expand(table, fail)
    scenario = _build(Scenario, table, "", where)
    _check(scenario, where)
    return scenario
