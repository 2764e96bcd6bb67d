"""The loop's parts, built once from the runs of one call: the loop's one builder.

:func:`build` turns the runs of one call of the loop (one scenario per run: the same one for
a batch of seeds, or the points of a search, :mod:`validation.loop.batch`) into what the loop
and its plant are made of:

* the time grid (:class:`Clock`) and the formation's offsets ``f_i`` (Table 2, Eq. 10);
* the exchange (:class:`Exchange`): the graphs and their observers (Eq. 5-7, or Appendix B's
  LQR gain), the delay of every step of every run, the delay lines or the network that carry
  the messages, the followers' navigation errors and the leader's planned reference;
* the law's inputs (:class:`LawParts`, Eq. 11) and the criterion's and metrics' settings;
* the plant's inputs (:class:`PlantParts`): initial states, gust, turbulence, steady wind,
  loading and seed, per run where the runs differ.

Nothing after it reads the scenario: the loop (:mod:`validation.loop.simulate`) and every
plant factory receive built parts. A plant factory is ``(PlantParts) -> Plant``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from wingman.aircraft.wind import SteadyWind
from wingman.controllers.delay import DelayLine, delay_steps, random_delay_steps
from wingman.controllers.laws import LawSetup
from wingman.controllers.model import LeaderReference
from wingman.controllers.network import LossModel, Network
from wingman.controllers.observer import (
    DelayedObserver,
    DiscreteObserver,
    lqr_correction,
    scalar_correction,
)
from wingman.controllers.topology import Topology
from wingman.validation.loop import batch
from wingman.validation.loop.navigation import NavigationErrors
from wingman.validation.loop.scenario import (
    ControllerSpec,
    CriterionSpec,
    GustSpec,
    MetricsSpec,
    Scenario,
    TurbulenceSpec,
)


@dataclass(frozen=True)
class Clock:
    """The control grid: ``t = k dt_s``, the horizon, and the criterion's cap (steps)."""

    rate_hz: int
    dt_s: float
    horizon_steps: int
    cap_steps: int
    horizon_s: float


@dataclass(frozen=True)
class PlantParts:
    """What a plant is built from: initial states, disturbances, loading (no scenario).

    ``followers_x`` and ``gust_peaks_mps`` hold every run's own values; ``per_run`` says
    that the runs differ in them (a batch of search points), so that a plant moves a gust
    front through each run's own formation.
    """

    name: str  # the scenario's, for messages
    n_runs: int
    n_followers: int
    dt_s: float
    leader_x: np.ndarray  # (6,) inertial
    followers_x: np.ndarray  # (R, N, 6) inertial
    per_run: bool
    gust: GustSpec  # the batch's timing and model; its vector is run 0's
    gust_peaks_mps: np.ndarray  # (R, 3) ENU, zero: no gust
    turbulence: TurbulenceSpec
    wind: SteadyWind
    reference: LeaderReference | None  # the leader's planned path (manoeuvres), else None
    seed: int
    mass_factor: float


@dataclass(frozen=True)
class LawParts:
    """What the law (Eq. 11) is built with; the plant's limits come in :meth:`setup`."""

    controller: ControllerSpec
    topology: Topology
    offsets: np.ndarray
    dt_s: float
    n_runs: int

    def setup(self, limits: dict | None = None) -> LawSetup:
        """The :class:`controllers.laws.LawSetup` of the law, with the plant's ``limits``."""
        c = self.controller
        return LawSetup(
            self.topology,
            np.array(c.feedback_gains, dtype=float),
            c.position_gain,
            c.velocity_gain,
            c.coupling_gain,
            c.coupling_form,
            self.offsets,
            self.dt_s,
            self.n_runs,
            dict(c.params),
            limits,
        )


@dataclass
class Exchange:
    """Messages and observers as built (the loop's ``_Comms`` runs them).

    With the paper's network (``network`` None) the messages go through ``line`` with one
    delay per run or per link (``links``, ``(K+1, R)`` or ``(K+1, R, N, N)`` steps); otherwise
    ``network`` decides which message each receiver holds, ``line`` keeps up to ``longest``
    steps of them and ``leader_line`` the leader's, for ``delayed_observer``.
    """

    dt_s: float
    delays: np.ndarray  # (K+1, R) delay in control steps
    observers: list[tuple[int, DiscreteObserver]]  # (start step, observer), base graph first
    reference: LeaderReference | None
    navigation: NavigationErrors | None
    line: DelayLine
    links: np.ndarray | None = None
    network: Network | None = None
    delayed_observer: DelayedObserver | None = None
    leader_line: DelayLine | None = None
    longest: int = 0


@dataclass
class LoopParts:
    """Everything one call of the loop is made of (see the module docstring)."""

    name: str
    n_runs: int
    n_followers: int
    seeds: list[int]
    clock: Clock
    offsets: np.ndarray  # (N, 6) f_i
    observer_init: str  # "leader" or "zero"
    exchange: Exchange
    law: LawParts
    criterion: CriterionSpec
    metrics: MetricsSpec
    plant: PlantParts


def observer_correction(scenario: Scenario) -> np.ndarray:
    """The observer's per-axis correction gain ``K_c`` (Eq. 7 or Appendix B)."""
    o = scenario.observer
    if o.design == "scalar":
        return scalar_correction(o.gain)
    correction, _ = lqr_correction(
        scenario.build_topology(), o.lqr_q_position, o.lqr_q_velocity, o.lqr_r, o.lqr_c_factor
    )
    return correction


def build(runs: Sequence[Scenario], seeds: Sequence[int], per_run: bool = False) -> LoopParts:
    """The parts of one call of the loop over ``runs`` (one scenario per run).

    Parameters
    ----------
    runs : sequence of Scenario
        One per run; everything but :data:`validation.loop.batch.VARIED` is the first run's.
    seeds : sequence of int
        One per run (random delays, navigation errors, the network's losses).
    per_run : bool
        The runs differ (a batch of search points, checked by the caller): the plant takes
        each run's initial states and gust.
    """
    s, seeds = runs[0], list(seeds)
    n_runs = len(seeds)
    rate = s.simulation.rate_hz
    clock = Clock(rate, s.dt_s, s.n_steps, s.max_steps, s.simulation.horizon_s)
    reference = s.leader_reference() if s.leader.manoeuvres else None
    topology = s.build_topology()
    offsets = s.offsets()
    plant = _plant(runs, n_runs, per_run, reference)
    return LoopParts(
        s.name,
        n_runs,
        s.n_followers,
        seeds,
        clock,
        offsets,
        s.observer.init,
        _exchange(runs, seeds, topology, reference),
        LawParts(s.controller, topology, offsets, s.dt_s, n_runs),
        s.criterion,
        s.metrics,
        plant,
    )


def plant_parts(scenario: Scenario, n_runs: int = 1) -> PlantParts:
    """The plant's parts of ``n_runs`` runs of one scenario (a plant built outside the loop)."""
    reference = scenario.leader_reference() if scenario.leader.manoeuvres else None
    return _plant([scenario] * n_runs, n_runs, False, reference)


def _plant(
    runs: Sequence[Scenario], n_runs: int, per_run: bool, reference: LeaderReference | None
) -> PlantParts:
    s = runs[0]
    followers = (
        batch.followers_initial(runs)
        if per_run
        else np.repeat(s.followers_initial()[None], n_runs, axis=0)
    )
    peaks = (
        batch.gust_peaks_mps(runs)
        if per_run
        else np.repeat(s.gust.peak_vector_mps()[None], n_runs, axis=0)
    )
    return PlantParts(
        s.name,
        n_runs,
        s.n_followers,
        s.dt_s,
        s.leader_initial(),
        followers,
        per_run,
        s.gust,
        peaks,
        s.turbulence,
        s.wind.steady(),
        reference,
        s.simulation.seed,
        s.loading.mass_factor,
    )


def _delay_table(runs: Sequence[Scenario], seeds: list[int]) -> np.ndarray:
    """``(K+1, R)`` delay in control steps at every step of every run."""
    scenario = runs[0]
    d, rate, n = scenario.delay, scenario.simulation.rate_hz, scenario.max_steps + 1
    if d.kind == "none":
        return np.zeros((n, len(runs)), dtype=np.int64)
    if d.kind == "fixed":
        steps = [delay_steps(tau_s, rate) for tau_s in batch.fixed_delays_s(runs)]
        return np.repeat(np.array([steps], dtype=np.int64), n, axis=0)
    rngs = [np.random.default_rng(np.random.SeedSequence(s).spawn(1)[0]) for s in seeds]
    return random_delay_steps(rngs, d.min_s, d.max_s, delay_steps(d.period_s, rate), n, rate)


def _exchange(
    runs: Sequence[Scenario],
    seeds: list[int],
    topology: Topology,
    reference: LeaderReference | None,
) -> Exchange:
    """The observers, delay lines and network of the runs (see :class:`Exchange`)."""
    scenario, n_runs = runs[0], len(runs)
    n, rate, dt = scenario.n_followers, scenario.simulation.rate_hz, scenario.dt_s
    net = scenario.network
    delays = _delay_table(runs, seeds)
    navigation = (
        None
        if scenario.navigation.is_exact()
        else NavigationErrors(scenario.navigation, n, dt, seeds)
    )
    k_c = observer_correction(scenario)
    known = scenario.observer.leader_model == "manoeuvre"
    graphs = scenario.graphs()
    observers = [
        (round(start * rate), DiscreteObserver(topo, k_c, dt, i == 0, known_input=known))
        for i, (start, topo) in enumerate(graphs)
    ]
    prehistory = scenario.delay.prehistory == "initial"
    extra = (
        np.array([[delay_steps(v, rate) for v in row] for row in scenario.delay.link_extra_s])
        if scenario.delay.link_extra_s
        else None
    )
    if net.is_ideal() and not scenario.topology.schedule:
        links = delays if extra is None else delays[:, :, None, None] + extra[None, None]
        line = DelayLine(n_runs, n, 12, int(links.max()), prehistory)
        return Exchange(dt, delays, observers, reference, navigation, line, links=links)
    extra = np.zeros((n, n), dtype=np.int64) if extra is None else extra
    rngs = [np.random.default_rng(np.random.SeedSequence(s).spawn(3)[2]) for s in seeds]
    loss = LossModel(
        net.loss,
        net.loss_probability,
        net.ge_good_to_bad,
        net.ge_bad_to_good,
        net.ge_loss_good,
        net.ge_loss_bad,
    )
    jitter = delay_steps(net.jitter_s, rate)
    network = Network(
        delays,
        extra,
        max(1, delay_steps(net.broadcast_period_s, rate)),
        jitter,
        loss,
        delay_steps(net.timeout_s, rate),
        [(round(start * rate), topo.follower_adjacency > 0) for start, topo in graphs],
        tuple(net.link_failure) or None,
        rngs,
    )
    lossy = net.loss != "none" or bool(net.link_failure)
    longest = (
        scenario.max_steps
        if lossy
        else int(delays.max() + extra.max() + jitter + max(1, round(net.broadcast_period_s * rate)))
    )
    delayed = (
        DelayedObserver(topology, k_c, dt, known) if net.observer_messages == "delayed" else None
    )
    # the observers' estimates travel too only when the observers use them
    width = 12 if delayed is None else 18
    return Exchange(
        dt,
        delays,
        observers,
        reference,
        navigation,
        DelayLine(n_runs, n, width, longest, prehistory),
        network=network,
        delayed_observer=delayed,
        leader_line=DelayLine(n_runs, 1, 6, int(delays.max()), prehistory),
        longest=longest,
    )
