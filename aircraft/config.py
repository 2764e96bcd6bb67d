"""Per-aircraft configuration (one TOML per supported aircraft beside this file).

The dataclasses are plain data; :func:`validation.loop.scenario.load_aircraft` reads and checks the
TOML. ``[authority]`` and ``[gains]`` are written by ``wingman identify NAME``, which
measures them on the JSBSim model at the trim point (see that module).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TrimSpec:
    """Cruise trim point: the leader's speed and altitude for this aircraft."""

    speed_mps: float
    altitude_m: float
    mixture: float = 1.0
    payload_kg: float = 0.0  # added to the model's first point mass (the pilot)


@dataclass(frozen=True)
class LimitsSpec:
    """Envelope: protection limits (commands are clipped) and failure limits (run ends)."""

    bank_max_deg: float
    load_factor_max: float
    load_factor_min: float
    alpha_max_deg: float
    speed_min_mps: float
    speed_max_mps: float
    climb_max_deg: float
    dive_max_deg: float
    fail_alpha_deg: float
    fail_speed_min_mps: float
    fail_speed_max_mps: float
    fail_load_factor: float
    fail_bank_deg: float
    floor_agl_m: float


@dataclass(frozen=True)
class AuthoritySpec:
    """Acceleration authority measured at trim (m/s^2): along track, lateral, vertical."""

    along_track_max_mps2: float
    along_track_min_mps2: float
    lateral_mps2: float
    vertical_up_mps2: float
    vertical_down_mps2: float


@dataclass(frozen=True)
class GainsSpec:
    """Inner-loop gains (per control period) and the identified lag of the loops."""

    bank_p: float
    roll_rate_d: float
    load_p: float
    load_i: float
    pitch_rate_d: float
    thrust_ff: float
    thrust_p: float
    thrust_i: float
    sideslip_p: float
    lift_i: float = 0.5
    lag_s: float = 0.0


@dataclass(frozen=True)
class LeaderSpec:
    """The leader's own autopilot: PD tracking of its constant-velocity reference."""

    position_gain: float = 0.05
    velocity_gain: float = 0.5


@dataclass(frozen=True)
class AircraftConfig:
    """One supported aircraft: JSBSim model, trim point, limits, authority and gains."""

    name: str
    model: str
    trim: TrimSpec
    limits: LimitsSpec
    authority: AuthoritySpec
    gains: GainsSpec
    leader: LeaderSpec = LeaderSpec()
