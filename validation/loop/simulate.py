"""The simulation loop: observer + controller + delay lines around any plant.

One loop drives every plant: at each control step it measures the plant, transmits the
follower messages, reads them back through the delay lines, computes Eq. 11 and advances the
plant and the observers (Eq. 5-7). The run is recorded as a typed :class:`Run`.

A run ends at the scenario's horizon when the "held" criterion (:mod:`validation.loop.criterion`)
can decide there; otherwise it goes on, judged every half window, until the verdict is clear or
``criterion.cap_s`` is reached. It also ends early when it fails (left the envelope, or its
state stopped being finite). The paper's metrics cover the horizon only.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial

import numpy as np
from wingman.aircraft.envelope import EnvelopeExceeded
from wingman.controllers.laws import (
    BUILTIN_LAWS,
    LawError,
    LawInput,
    Messages,
    build_law,
    formation_errors,
)
from wingman.validation.loop import batch
from wingman.validation.loop.criterion import (
    TRACK_HZ,
    Verdict,
    envelope,
    judge,
    stiffest_crossing_frequency_rad_s,
)
from wingman.validation.loop.guest import LawGuard
from wingman.validation.loop.metrics import SummaryAccumulator, diverged
from wingman.validation.loop.parts import Exchange, LoopParts, PlantParts, build
from wingman.validation.loop.plants import IdealPlant, Plant
from wingman.validation.loop.scenario import Scenario, ScenarioError

RUNAWAY = 1e100  # a state component beyond this is a numerical divergence (reason nan)


@dataclass(frozen=True)
class Run:
    """Time series of one run on the control grid (``K + 1`` samples, ``t = k dt``).

    Attributes
    ----------
    scenario, plant : str
        Names of the scenario and the plant that produced it.
    failure : dict or None
        ``{reason, time_s, aircraft, detail}`` when the plant left its envelope; the series
        then end at the failure.
    horizon_s : float
        The scenario's horizon: the paper's metrics stop there, the series may go on.
    verdict : Verdict or None
        What the "held" criterion decided (None for runs built by hand).
    extras : dict
        Plant-specific logs (the JSBSim plant's inner-loop and acceleration records).
    t_s : numpy.ndarray
        ``(K+1,)`` time in s.
    x : numpy.ndarray
        ``(K+1, N, 6)`` follower states (ENU position m, velocity m/s).
    x0 : numpy.ndarray
        ``(K+1, 6)`` leader state.
    xhat : numpy.ndarray
        ``(K+1, N, 6)`` observer estimates of the leader state.
    u_mps2 : numpy.ndarray
        ``(K+1, N, 3)`` commanded accelerations (held from each sample to the next).
    tau_s : numpy.ndarray
        ``(K+1,)`` delay in effect at each step (Fig. 18a).
    offsets : numpy.ndarray
        ``(N, 6)`` desired relative states ``f_i``.
    """

    scenario: str
    plant: str
    t_s: np.ndarray
    x: np.ndarray
    x0: np.ndarray
    xhat: np.ndarray
    u_mps2: np.ndarray
    tau_s: np.ndarray
    offsets: np.ndarray
    failure: dict | None = None
    extras: dict = field(default_factory=dict)
    horizon_s: float = float("inf")
    verdict: Verdict | None = None

    @property
    def sigma(self) -> np.ndarray:
        """``(K+1, N, 6)`` errors against the true leader ``sigma_i = x_i - x_0 - f_i`` (Eq. 10)."""
        return self.x - self.x0[:, None, :] - self.offsets

    def to_frame(self):
        """The run as a pandas DataFrame, one row per sample (for notebooks).

        Columns: ``t_s``, ``tau_s``, the leader's ``p0_x``.. ``v0_z``, and per follower i
        ``p{i}_x``.. ``v{i}_z`` (state), ``sigma{i}_x``.. (error, Eq. 10), ``u{i}_x``.. (command).
        """
        import pandas as pd

        cols: dict[str, np.ndarray] = {"t_s": self.t_s, "tau_s": self.tau_s}
        names = [f"{q}_{a}" for q in ("p", "v") for a in "xyz"]
        for j, name in enumerate(names):
            cols[name.replace("_", "0_", 1)] = self.x0[:, j]
        sigma = self.sigma
        for i in range(self.x.shape[1]):
            for j, name in enumerate(names):
                q, a = name.split("_")
                cols[f"{q}{i + 1}_{a}"] = self.x[:, i, j]
                cols[f"sigma{i + 1}_{q}{a}"] = sigma[:, i, j]
            for j, a in enumerate("xyz"):
                cols[f"u{i + 1}_{a}"] = self.u_mps2[:, i, j]
        return pd.DataFrame(cols)


class _Comms:
    """Messages and observers at run time: the paper's exchange, or the network of ``[network]``.

    With the paper's network (every message every step, one delay per run or per link) the
    messages go through one delay line and the observers exchange their estimates without
    delay (Eq. 5-7). Otherwise :class:`controllers.network.Network` decides, step by step,
    which message each receiver holds and how old it is; with ``network.observer_messages =
    "delayed"`` the observers use those messages too (:class:`DelayedObserver`). The parts
    are built by :func:`validation.loop.parts.build` (:class:`~validation.loop.parts.Exchange`).
    """

    def __init__(self, parts: Exchange) -> None:
        self.delays, self._dt = parts.delays, parts.dt_s
        self.navigation = parts.navigation
        self._observers, self._reference = parts.observers, parts.reference
        self.network, self._line = parts.network, parts.line
        self._links, self._leader = parts.links, parts.leader_line
        self._delayed_observer, self._longest = parts.delayed_observer, parts.longest

    def exchange(self, k: int, x, xhat, rho, x0) -> Messages:
        """Transmit this step's messages and return what each follower holds."""
        dt = self._dt
        if self.network is None:
            self._line.push(k, np.concatenate([rho, x], axis=-1))
            received, available = self._line.read(k, self._links[k])
            self._held = None
            return Messages(received[..., :6], received[..., 6:], available, self._links[k] * dt)
        parts = [rho, x] if self._delayed_observer is None else [rho, x, xhat]
        self._line.push(k, np.concatenate(parts, axis=-1))
        self._leader.push(k, x0[:, None, :])
        ages, heard = self.network.step(k)
        self._held = None
        links = self.network.graph(k)
        everyone = (heard | ~links).all() and (ages == ages[:, :1, :1])[:, links].all()
        if self._delayed_observer is None and everyone:
            # every link as late as the others: the paper's exchange, the same arithmetic
            steps = ages[:, 0, 0]
            received, available = self._line.read(k, steps)
            return Messages(received[..., :6], received[..., 6:12], available, steps * dt)
        received, arrived = self._line.read(k, np.minimum(ages, self._longest))
        available = heard & arrived
        if self._delayed_observer is not None:
            self._held = (received[..., 12:], available, self._leader.read(k, self.delays[k]))
        return Messages(received[..., :6], received[..., 6:12], available, ages * dt)

    def observe(self, k: int, xhat: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """Advance the observers one step (Eq. 5-7), as the messages allow."""
        a0 = None
        if self._reference is not None:  # the leader's planned acceleration over the step
            a0 = np.broadcast_to(self._reference.accel(k), (xhat.shape[0], 3))
        if self._delayed_observer is not None:
            neighbours, heard, (leader, leader_ok) = self._held
            n = xhat.shape[1]
            leader_all = np.repeat(leader, n, axis=1)
            leader_heard = np.repeat(leader_ok[:, None], n, axis=1)
            return self._delayed_observer.step(
                xhat, neighbours, heard, leader_all, leader_heard, a0
            )
        observer = self._observers[0][1]
        for start, obs in self._observers:
            if start <= k:
                observer = obs
        return observer.step(xhat, x0, a0)


class _Recorder:
    """Loop sink that keeps every sample (for :func:`simulate`)."""

    def __init__(self, n_samples: int, n_runs: int, n: int) -> None:
        shape = (n_samples, n_runs)
        self.x, self.xhat = np.empty((*shape, n, 6)), np.empty((*shape, n, 6))
        self.x0, self.u = np.empty((*shape, 6)), np.empty((*shape, n, 3))

    def __call__(self, k: int, x, x0, xhat, u, alive: np.ndarray) -> None:
        self.x[k], self.x0[k], self.xhat[k], self.u[k] = x, x0, xhat, u


class _Summariser:
    """Loop sink that feeds :class:`~validation.loop.metrics.SummaryAccumulator` in time chunks."""

    def __init__(self, parts: LoopParts, chunk: int) -> None:
        m, n_runs = parts.metrics, parts.n_runs
        self.acc = SummaryAccumulator(
            n_runs, m.settling_fraction, m.observer_fraction, parts.clock.horizon_steps + 1
        )
        self._dt, self._chunk = parts.clock.dt_s, chunk
        n = parts.n_followers
        self._sigma = np.empty((chunk, n_runs, n, 6))
        self._obs = np.empty((chunk, n_runs, n, 6))
        self._alive = np.empty((chunk, n_runs), dtype=bool)
        self._offsets = parts.offsets
        self._start = 0
        self._filled = 0

    def __call__(self, k: int, x, x0, xhat, u, alive: np.ndarray) -> None:
        j = k - self._start
        np.subtract(x, x0[:, None, :], out=self._sigma[j])
        self._sigma[j] -= self._offsets
        np.subtract(xhat, x0[:, None, :], out=self._obs[j])
        self._alive[j] = alive
        self._filled = j + 1
        if j + 1 == self._chunk:
            self.flush()

    def flush(self) -> None:
        """Hand the buffered samples to the accumulator."""
        m = self._filled
        if m == 0:
            return
        t = (self._start + np.arange(m)) * self._dt
        obs = self._obs[:m]
        obs_err = np.sqrt(np.einsum("krni,krni->krn", obs, obs))
        self.acc.update(t, self._sigma[:m], obs_err, self._alive[:m])
        self._start += m
        self._filled = 0


@dataclass
class _Outcome:
    """How the runs of one call of the loop ended."""

    plant: str
    delays: np.ndarray  # (K+1, R) delay in control steps
    samples: np.ndarray  # (R,) samples recorded per run (a failed or decided run stops early)
    failures: list[dict | None]
    verdicts: list[Verdict]
    extras: dict


def _loop(
    parts: LoopParts, plant_factory: Callable[[PlantParts], Plant], sink: Callable[..., None]
) -> _Outcome:
    """Step observer + Eq. 11 + delay lines around a plant; hand every sample to ``sink``.

    ``parts`` are the runs' built parts (:func:`validation.loop.parts.build`): the same
    scenario for a batch of seeds, or the points of a search (:mod:`validation.loop.batch`),
    which differ only in what the plant and the delay lines take per run.

    A run fails, and records no further samples, when its plant leaves the envelope
    (:class:`~aircraft.envelope.EnvelopeExceeded` for a one-run plant, or the plant's own
    ``failures()`` for a batched one) or when its state stops being finite (reason ``nan``);
    the other runs of the batch go on.
    """
    c = parts.law.controller
    comms = _Comms(parts.exchange)
    plant = plant_factory(parts.plant)
    setup = parts.law.setup(getattr(plant, "limits", None))
    omega = stiffest_crossing_frequency_rad_s(setup.pi, c.position_gain, c.velocity_gain)
    ended = _Ended(parts, omega)
    try:
        with LawGuard(f"{parts.name}: controller.law {c.law!r}", c.law_timeout_s) as guard:
            try:
                law = guard.build(lambda: build_law(c.law, setup))
            except LawError as exc:
                raise ScenarioError(f"{parts.name}: controller.law: {exc}") from None
            # users' code runs guarded (read-only copies, checked, timed); Wingman's own laws
            # are the loop's code and take the inputs as they are
            step = partial(guard.step, law) if c.law not in BUILTIN_LAWS else _trusted(law)
            with np.errstate(over="ignore", invalid="ignore"):  # non-finite states end a run
                _steps(parts, plant, step, comms, sink, ended)
    finally:
        extras = plant.extras() if hasattr(plant, "extras") else {}
        if hasattr(plant, "close"):
            plant.close()
    if comms.network is not None:
        extras = {
            **extras,
            "messages_sent": comms.network.sent,
            "messages_lost": comms.network.lost_count,
        }
    return _Outcome(plant.name, comms.delays, ended.samples, ended.failures, ended.verdicts, extras)


class _Ended:
    """Per-run bookkeeping: the envelope the criterion judges, and when and why each run ended."""

    def __init__(self, parts: LoopParts, omega_rad_s: float) -> None:
        clock, n_runs = parts.clock, parts.n_runs
        self.samples = np.full(n_runs, clock.cap_steps + 1)
        self.failures: list[dict | None] = [None] * n_runs
        self.verdicts: list[Verdict | None] = [None] * n_runs
        self.alive = np.ones(n_runs, dtype=bool)
        self._dt, self._omega = clock.dt_s, omega_rad_s
        self._crit = parts.criterion
        self._offsets = parts.offsets
        rate = clock.rate_hz
        self._every = max(1, round(rate / TRACK_HZ))
        self._horizon, self._cap = clock.horizon_steps, clock.cap_steps
        self._check_every = max(1, round(0.5 * self._crit.window_s * rate))
        self._t: list[float] = []
        self._err: list[np.ndarray] = []
        self._amp: list[np.ndarray] = []

    def fail(self, r: int, samples: int, failure: dict) -> None:
        if self.alive[r]:
            self.alive[r] = False
            self.samples[r] = samples
            self.failures[r] = failure

    def non_finite(self, k: int, x: np.ndarray, x0: np.ndarray) -> None:
        """End the runs whose measured state at step ``k`` is not finite (reason ``nan``)."""
        if np.abs(x).max() < RUNAWAY and np.isfinite(x0).all():  # NaN compares False
            return
        sane = np.isfinite(x).all(axis=(1, 2)) & np.isfinite(x0).all(axis=1)
        sane &= (np.abs(x) < RUNAWAY).all(axis=(1, 2))  # beyond it, squares overflow
        bad = ~sane & self.alive
        for r in np.flatnonzero(bad):
            detail = "non-finite or runaway state (the loop diverged numerically)"
            failure = {"reason": "nan", "time_s": k * self._dt, "aircraft": None, "detail": detail}
            self.fail(int(r), k, failure)

    def bad_command(self, k: int, u: np.ndarray, x: np.ndarray) -> None:
        """End the runs whose law returned a non-finite command.

        Reason ``nan`` when the state had already run away (beyond 1e100: the command
        overflowed), ``law`` when the law failed on a sane state.
        """
        if np.isfinite(u).all():
            return
        bad = ~np.isfinite(u).all(axis=(1, 2)) & self.alive
        for r in np.flatnonzero(bad):
            runaway = np.abs(x[r]).max() > RUNAWAY
            reason, detail = (
                ("nan", "non-finite command: the loop diverged numerically")
                if runaway
                else ("law", "the law returned a non-finite command")
            )
            failure = {"reason": reason, "time_s": k * self._dt, "aircraft": None, "detail": detail}
            self.fail(int(r), k, failure)

    def track(self, k: int, x: np.ndarray, x0: np.ndarray) -> None:
        """Keep the envelope at about TRACK_HZ; at checkpoints, end the runs now decided."""
        last = k == self._cap
        if k % self._every == 0 or last:
            err, amp = envelope(x - x0[:, None, :] - self._offsets, self._omega)
            self._t.append(k * self._dt)
            self._err.append(err)
            self._amp.append(amp)
        if k < self._horizon or ((k - self._horizon) % self._check_every and not last):
            return
        t, err, amp = np.array(self._t), np.array(self._err), np.array(self._amp)
        c = self._crit
        for r in np.flatnonzero(self.alive):
            v = judge(t, err[:, r], amp[:, r], c, last, None, self._horizon * self._dt)
            if v is not None:
                self.verdicts[r] = v
                self.alive[r] = False
                self.samples[r] = k + 1

    def finish(self) -> None:
        """Verdicts of the failed runs (judged on what they have)."""
        t, err, amp = np.array(self._t), np.array(self._err), np.array(self._amp)
        c = self._crit
        for r, failure in enumerate(self.failures):
            if failure is not None:
                n = int(np.searchsorted(t, failure["time_s"], side="right"))
                self.verdicts[r] = judge(t[:n], err[:n, r], amp[:n, r], c, True, failure)


def _trusted(law: Callable[[LawInput], np.ndarray]) -> Callable[..., np.ndarray]:
    """A built-in law as the loop calls a guarded one (:meth:`LawGuard.step`)."""
    return lambda step, n_runs, n: law(step)


def _check_first_command(parts: LoopParts, u: np.ndarray) -> None:
    """A non-finite first command comes from the law, not from a diverged loop: bad input."""
    if not np.isfinite(u).all():
        raise ScenarioError(
            f"{parts.name}: controller.law {parts.law.controller.law!r} returned a non-finite "
            "command at the first step, from the scenario's initial state"
        )


def _steps(parts: LoopParts, plant, law, comms: _Comms, sink, ended: _Ended) -> None:
    """Step the loop; ``law(step, n_runs, n)`` is the guarded law (:meth:`LawGuard.step`)."""
    try:
        _step_all(parts, plant, law, comms, sink, ended)
    finally:
        ended.finish()


def _step_all(parts: LoopParts, plant, law, comms: _Comms, sink, ended: _Ended) -> None:
    n, k_max, dt = parts.n_followers, parts.clock.cap_steps, parts.clock.dt_s
    offsets = parts.offsets
    batched_failures = getattr(plant, "failures", None)
    x, x0 = plant.measure()
    nav = comms.navigation
    if parts.observer_init == "leader":
        xhat = x0[:, None, :].repeat(n, axis=1)
    else:
        xhat = np.zeros((x.shape[0], n, 6))
    for k in range(k_max + 1):
        if k:
            x, x0 = plant.measure()
        ended.non_finite(k, x, x0)
        if not ended.alive.any():
            return
        known = x if nav is None else nav(x)  # what each follower knows of itself
        rho = formation_errors(known, xhat, offsets)
        messages = comms.exchange(k, known, xhat, rho, x0)
        # the law's code runs only inside its guard: checked, read-only, quiet and timed
        u = law(LawInput(k, k * dt, known, xhat, rho, messages), x.shape[0], n)
        if k == 0:
            _check_first_command(parts, u)
        ended.bad_command(k, u, x)
        sink(k, x, x0, xhat, u, ended.alive.copy())
        ended.track(k, x, x0)
        if not ended.alive.any():
            return
        if k < k_max:
            try:
                plant.advance(u)
            except EnvelopeExceeded as exc:
                for r in np.flatnonzero(ended.alive):
                    ended.fail(int(r), k + 1, exc.as_dict())
                return
            if batched_failures is not None:
                for r, failure in enumerate(batched_failures()):
                    if failure is not None:
                        ended.fail(r, k + 1, failure)
            xhat = comms.observe(k, xhat, x0)


def simulate(
    scenario: Scenario,
    plant_factory: Callable[[PlantParts], Plant] = IdealPlant,
    seeds: list[int] | None = None,
) -> list[Run]:
    """Run a scenario on a plant, one run per seed, all runs stepped together.

    Parameters
    ----------
    scenario : Scenario
        The experiment.
    plant_factory : callable, optional
        ``(PlantParts) -> Plant`` (:class:`validation.loop.parts.PlantParts`: the initial
        states, disturbances and loading of the runs); the ideal double integrator by default.
    seeds : list of int, optional
        One seed per run (random delays are drawn from ``SeedSequence(seed)``); defaults to
        the scenario's seed, giving one run.

    Returns
    -------
    list of Run
        One recorded :class:`Run` per seed, in order.
    """
    seeds = [scenario.simulation.seed] if seeds is None else list(seeds)
    return _recorded(build([scenario] * len(seeds), seeds), plant_factory)


def simulate_batch(
    runs: Sequence[Scenario], plant_factory: Callable[[PlantParts], Plant] = IdealPlant
) -> list[Run]:
    """Fly the points of a search, scenarios that differ per run, in one loop.

    The runs may differ only in :data:`validation.loop.batch.VARIED` (the fixed delay, the
    gust, the initial positions); the plant takes each run's own values from its parts
    (``PlantParts.per_run``). Each run equals :func:`simulate` of its scenario alone, to
    round-off.

    Raises
    ------
    ValueError
        When the runs differ in anything else (:func:`validation.loop.batch.check_batch`).
    """
    runs = list(runs)
    batch.check_batch(runs)
    built = build(runs, [s.simulation.seed for s in runs], per_run=True)
    return _recorded(built, plant_factory)


def _recorded(built: LoopParts, plant_factory: Callable[[PlantParts], Plant]) -> list[Run]:
    clock = built.clock
    rec = _Recorder(clock.cap_steps + 1, built.n_runs, built.n_followers)
    out = _loop(built, plant_factory, rec)
    return [
        Run(
            scenario=built.name,
            plant=out.plant,
            t_s=np.arange(done) * clock.dt_s,
            x=rec.x[:done, r],
            x0=rec.x0[:done, r],
            xhat=rec.xhat[:done, r],
            u_mps2=rec.u[:done, r],
            tau_s=out.delays[:done, r] * clock.dt_s,
            offsets=built.offsets,
            failure=out.failures[r],
            extras=out.extras,
            horizon_s=clock.horizon_s,
            verdict=out.verdicts[r],
        )
        for r, done in enumerate(out.samples.tolist())
    ]


def simulate_summaries(
    scenario: Scenario,
    plant_factory: Callable[[PlantParts], Plant] = IdealPlant,
    seeds: list[int] | None = None,
    chunk_steps: int = 256,
) -> list[dict]:
    """Like :func:`simulate`, but keep only the scalar metrics (for large batches).

    Memory stays at ``chunk_steps`` samples whatever the horizon; the metrics equal
    :func:`validation.loop.metrics.summary` of the recorded runs.

    Returns
    -------
    list of dict
        One :meth:`~validation.loop.metrics.SummaryAccumulator.results` entry per seed.
    """
    seeds = [scenario.simulation.seed] if seeds is None else list(seeds)
    built = build([scenario] * len(seeds), seeds)
    sink = _Summariser(built, chunk_steps)
    out = _loop(built, plant_factory, sink)
    sink.flush()
    return [
        {**diverged(r, f), "failure": f, "criterion": v.as_dict()}
        for r, f, v in zip(sink.acc.results(), out.failures, out.verdicts, strict=True)
    ]
