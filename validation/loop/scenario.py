"""Scenarios: frozen, validated descriptions of one experiment, loaded from TOML.

A scenario file has one table per section below. ``base = "NAME"`` at the top makes a file a
variant of another built-in scenario: its tables are merged key by key over the base. Unknown
or ill-typed keys are errors that name the key and the file; cross-field checks (sizes, the
delay grid, the spanning tree of Lemma A1) name the keys involved.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np

from aircraft.config import AircraftConfig
from controllers.delay import delay_steps
from controllers.topology import CouplingForm, Topology, TopologyError

Vec3 = tuple[float, float, float]


class ScenarioError(ValueError):
    """A scenario that cannot be loaded or run; the message names the file and key."""


@dataclass(frozen=True)
class SimulationSpec:
    """Time grid: horizon and control rate (control period ``1 / rate_hz``), master seed."""

    horizon_s: float = 60.0
    rate_hz: int = 60
    seed: int = 0


@dataclass(frozen=True)
class LeaderSpec:
    """Leader UAV0 initial state (Table 3); it flies ``x_0' = A x_0`` (constant velocity)."""

    position_m: Vec3
    velocity_mps: Vec3


@dataclass(frozen=True)
class FormationSpec:
    """Desired offsets ``f_i`` (Table 2) and follower initial states (Table 3)."""

    offsets_m: tuple[Vec3, ...]
    initial_position_m: tuple[Vec3, ...]
    initial_velocity_mps: tuple[Vec3, ...] = ()


@dataclass(frozen=True)
class TopologySpec:
    """Lambda (leader first, row = receiver) and the pinning ``g_i`` of the followers."""

    adjacency: tuple[tuple[float, ...], ...]
    pinning: tuple[float, ...]


@dataclass(frozen=True)
class ObserverSpec:
    """Leader-state observer (Eq. 5-7): scalar gain or Appendix B LQR, and its start."""

    design: Literal["scalar", "lqr"] = "scalar"
    gain: float = 10.0
    init: Literal["leader", "zero"] = "leader"
    lqr_q_position: float = 1.0
    lqr_q_velocity: float = 1.0
    lqr_r: float = 1.0
    lqr_c_factor: float = 1.0


@dataclass(frozen=True)
class ControllerSpec:
    """Formation law (Eq. 9, 11): ``F`` blocks, ``K_i^u``, coupling gain and form, variant."""

    feedback_gains: tuple[float, ...]
    position_gain: float = 0.02
    velocity_gain: float = 0.1
    coupling_gain: float = 0.3
    coupling_form: CouplingForm = "plus_laplacian"
    law: Literal["delay_aware", "delay_unaware"] = "delay_aware"


@dataclass(frozen=True)
class DelaySpec:
    """Communication delay (Sec. 5.2-5.3): none, fixed ``tau_s`` or random in a range."""

    kind: Literal["none", "fixed", "random"] = "fixed"
    tau_s: float = 0.2
    min_s: float = 0.15
    max_s: float = 0.25
    period_s: float = 0.5
    prehistory: Literal["none", "initial"] = "none"
    link_extra_s: tuple[tuple[float, ...], ...] = ()  # per link (receiver, sender), added


@dataclass(frozen=True)
class GustSpec:
    """1-cosine gust of Sec. 5.3 (wind speed in m/s; zero amplitude means no gust)."""

    amplitude_mps: float = 0.0
    direction: Vec3 = (1.0, 0.0, 0.0)
    start_s: float = 5.0
    duration_s: float = 5.0
    apply_to_leader: bool = False


@dataclass(frozen=True)
class TurbulenceSpec:
    """Dryden turbulence for JSBSim runs (the ideal model has no equivalent and ignores it)."""

    kind: Literal["none", "milspec", "tustin"] = "none"
    severity: int = 3
    wind_20ft_mps: float = 7.7


@dataclass(frozen=True)
class MetricsSpec:
    """Bands for settling time and observer convergence, as fractions of the initial error."""

    settling_fraction: float = 0.02
    observer_fraction: float = 0.01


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

    def build_topology(self) -> Topology:
        """Build the :class:`~controllers.topology.Topology` of this scenario."""
        return Topology(np.array(self.topology.adjacency), np.array(self.topology.pinning))

    def offsets(self) -> np.ndarray:
        """``(N, 6)`` desired relative states ``f_i`` (positions of Table 2, zero velocity)."""
        f = np.zeros((self.n_followers, 6))
        f[:, :3] = np.array(self.formation.offsets_m)
        return f

    def leader_initial(self) -> np.ndarray:
        """``(6,)`` leader initial state."""
        return np.array([*self.leader.position_m, *self.leader.velocity_mps], dtype=float)

    def followers_initial(self) -> np.ndarray:
        """``(N, 6)`` follower initial states (velocity defaults to the leader's)."""
        x = np.zeros((self.n_followers, 6))
        x[:, :3] = np.array(self.formation.initial_position_m)
        vel = self.formation.initial_velocity_mps
        x[:, 3:] = np.array(vel) if vel else np.array(self.leader.velocity_mps)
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
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_type_name(args[0])}"
        return f"a list of {len(args)} {_type_name(args[0])}"
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(
        tp, str(tp)
    )


def _convert(value: Any, tp: Any, key: str, where: str) -> Any:
    """Check ``value`` against the annotation ``tp`` and convert it (lists become tuples)."""
    bad = ScenarioError(f"{where}: {key}: expected {_type_name(tp)}, got {value!r}")
    origin = typing.get_origin(tp)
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
    raise TypeError(f"unsupported annotation {tp!r}")  # pragma: no cover - programming error


def _build(cls: type, table: dict[str, Any], section: str, where: str) -> Any:
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    prefix = f"{section}." if section else ""
    for key in table:
        if key not in fields:
            raise ScenarioError(
                f"{where}: unknown key {prefix}{key} (known: {', '.join(sorted(fields))})"
            )
    kwargs = {}
    for name, f in fields.items():
        if name in table:
            kwargs[name] = _convert(table[name], hints[name], f"{prefix}{name}", where)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ScenarioError(f"{where}: missing key {prefix}{name}")
    return cls(**kwargs)


def _check(s: Scenario, where: str) -> None:
    """Cross-field checks; each error names the key(s) involved."""

    def fail(msg: str) -> None:
        raise ScenarioError(f"{where}: {msg}")

    sim, d, n = s.simulation, s.delay, s.n_followers
    if sim.horizon_s <= 0:
        fail(f"simulation.horizon_s must be > 0, got {sim.horizon_s}")
    if sim.rate_hz <= 0:
        fail(f"simulation.rate_hz must be > 0, got {sim.rate_hz}")
    if sim.seed < 0:
        fail(f"simulation.seed must be >= 0, got {sim.seed}")
    if n < 1:
        fail("formation.offsets_m needs at least one follower")
    for key in ("initial_position_m", "initial_velocity_mps"):
        got = len(getattr(s.formation, key))
        if got != n and not (key == "initial_velocity_mps" and got == 0):
            fail(f"formation.{key} has {got} rows, formation.offsets_m has {n}")
    if len(s.controller.feedback_gains) != n:
        fail(f"controller.feedback_gains has {len(s.controller.feedback_gains)} values, need {n}")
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
    for key in ("tau_s", "min_s", "max_s", "period_s"):
        if getattr(d, key) < 0:
            fail(f"delay.{key} must be >= 0, got {getattr(d, key)}")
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
                    delay_steps(value, sim.rate_hz)
    except ValueError as exc:
        fail(f"delay: {exc}")
    g = s.gust
    if g.duration_s <= 0 or g.start_s < 0:
        fail("gust.start_s must be >= 0 and gust.duration_s > 0")
    if g.amplitude_mps != 0 and not any(g.direction):
        fail("gust.direction must be a non-zero vector")
    for key in ("settling_fraction", "observer_fraction"):
        if not 0 < getattr(s.metrics, key) < 1:
            fail(f"metrics.{key} must be in (0, 1)")
    try:
        s.build_topology().require_spanning_tree()
    except TopologyError as exc:
        fail(f"topology: {exc}")


def _builtin(folder) -> list[str]:
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def builtin_aircraft() -> list[str]:
    """Names of the aircraft files shipped in ``aircraft/``."""
    return _builtin(resources.files("aircraft"))


def builtin_specs() -> list[str]:
    """Names of the Monte Carlo specs shipped in ``validation/montecarlo``."""
    return _builtin(resources.files("validation") / "montecarlo")


def builtin_names() -> list[str]:
    """Names of the scenarios shipped in ``validation/scenarios``."""
    return _builtin(resources.files("validation") / "scenarios")


def read_toml(name_or_path: str, folder, kind: str) -> tuple[dict[str, Any], str]:
    """Read a built-in TOML of ``folder`` by name, or any TOML file by path.

    Returns the table and the name to use in messages; every problem is a ScenarioError that
    names the file (``kind`` says what was wanted: scenario, aircraft, ...).
    """
    if name_or_path.endswith(".toml") or "/" in name_or_path:
        where = name_or_path
        try:
            text = Path(name_or_path).read_text()
        except OSError as exc:
            raise ScenarioError(f"{where}: cannot read {kind} file ({exc.strerror})") from None
    else:
        names = _builtin(folder)
        if name_or_path not in names:
            raise ScenarioError(f"unknown {kind} {name_or_path!r}; built-in: {', '.join(names)}")
        where = f"{name_or_path}.toml"
        text = (folder / where).read_text()
    try:
        return tomllib.loads(text), where
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: not valid TOML ({exc})") from None


def aircraft_path(name: str) -> Path:
    """Path of a built-in aircraft file (``aircraft/NAME.toml``)."""
    return Path(str(resources.files("aircraft") / f"{name}.toml"))


def load_aircraft(name_or_path: str) -> AircraftConfig:
    """Load an aircraft TOML (``aircraft/NAME.toml`` or a path) into an :class:`AircraftConfig`.

    Raises
    ------
    ScenarioError
        On an unknown name, unreadable file, or unknown / ill-typed key.
    """
    table, where = read_toml(name_or_path, resources.files("aircraft"), "aircraft")
    return _build(AircraftConfig, table, "", where)


def _read_table(name_or_path: str) -> tuple[dict[str, Any], str]:
    folder = resources.files("validation") / "scenarios"
    table, where = read_toml(name_or_path, folder, "scenario")
    base = table.pop("base", None)
    if base is not None:
        if not isinstance(base, str):
            raise ScenarioError(f"{where}: base: expected a scenario name, got {base!r}")
        merged, _ = _read_table(base)
        for key, value in table.items():
            if isinstance(value, dict) and isinstance(merged.get(key), dict):
                merged[key] = {**merged[key], **value}
            else:
                merged[key] = value
        table = merged
    table.setdefault("name", Path(name_or_path).stem)
    return table, where


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``section.key=value``; the value is read as TOML, else taken as a bare string."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ScenarioError(f"--set expects section.key=value, got {text!r}")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return key, value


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
        target[key] = value
    scenario = _build(Scenario, table, "", where)
    _check(scenario, where)
    return scenario
