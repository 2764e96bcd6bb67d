"""Per-aircraft configuration (one TOML per supported aircraft beside this file).

The dataclasses are plain data; :func:`validation.loop.scenario.load_aircraft` reads and checks the
TOML. ``[authority]`` and ``[gains]`` come from ``wingman identify NAME``, which measures them
on the JSBSim model at the trim point (see that module); ``[pointmass]`` (the parameters of the
Appendix A point-mass twin, :mod:`aircraft.pointmass`) is what ``wingman identify NAME --write``
rewrites.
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
class PointMassSpec:
    """Parameters of the Appendix A point-mass twin, identified from the JSBSim airframe.

    Every value comes from :func:`aircraft.identify.identify_pointmass` at the trim altitude
    (``altitude_m``); the defaults (zeros, empty tables) mean "not identified", which the
    point-mass plant refuses. Forces are in the wind axes of the air-relative velocity
    (Appendix A, Eq. A1-A4): thrust along it, drag against it, lift normal to it.

    Attributes
    ----------
    altitude_m : float
        Altitude of the identification (the trim altitude); ``air_density_kgpm3`` is there.
    mass_kg, wing_area_m2, air_density_kgpm3, gravity_mps2 : float
        JSBSim's mass, reference wing area, density and gravity at that altitude.
    cd0, k_induced : float
        Drag polar ``CD = cd0 + k_induced CL^2`` fitted on trimmed points across the speed band.
    cl0, cl_alpha_per_rad : float
        Lift curve ``CL = cl0 + cl_alpha_per_rad * alpha`` (body angle of attack) at trim.
    cl_alpha_max : float
        ``CL`` at the protection angle of attack ``limits.alpha_max_deg`` (from the fit).
    thrust_speeds_mps, thrust_throttles : tuple of float
        Grid of the thrust table (true airspeed, normalised throttle).
    thrust_n : tuple of tuple of float
        Steady thrust (N) along the body x axis, one row per speed, one column per throttle.
    tau_thrust_s, tau_load_s, tau_bank_s : float
        First-order time constants of the closed inner loops' thrust (fitted on the along-track
        specific force; the point mass lags its throttle with it), load-factor (the point mass
        lags its lift coefficient) and bank channels.
    delay_thrust_s, delay_load_s, delay_bank_s : float
        Dead time of each channel fitted with its time constant.
    sustained_along_track_max_mps2, sustained_along_track_min_mps2 : float
        ``(T - D)/m`` at full throttle and idle with the trim speed held (informational: the
        protection uses ``[authority]``, as the JSBSim inner loops do).
    climb_rate_max_mps : float
        Best sustained climb rate at the trim speed (full throttle).
    """

    altitude_m: float = 0.0
    mass_kg: float = 0.0
    wing_area_m2: float = 0.0
    air_density_kgpm3: float = 0.0
    gravity_mps2: float = 0.0
    cd0: float = 0.0
    k_induced: float = 0.0
    cl0: float = 0.0
    cl_alpha_per_rad: float = 0.0
    cl_alpha_max: float = 0.0
    thrust_speeds_mps: tuple[float, ...] = ()
    thrust_throttles: tuple[float, ...] = ()
    thrust_n: tuple[tuple[float, ...], ...] = ()
    tau_thrust_s: float = 0.0
    tau_load_s: float = 0.0
    tau_bank_s: float = 0.0
    delay_thrust_s: float = 0.0
    delay_load_s: float = 0.0
    delay_bank_s: float = 0.0
    sustained_along_track_max_mps2: float = 0.0
    sustained_along_track_min_mps2: float = 0.0
    climb_rate_max_mps: float = 0.0

    @property
    def identified(self) -> bool:
        """Whether the table holds an identification (``wingman identify NAME --write``)."""
        return self.mass_kg > 0 and len(self.thrust_n) > 0


@dataclass(frozen=True)
class LeaderSpec:
    """The leader's own autopilot: PD tracking of its constant-velocity reference."""

    position_gain: float = 0.05
    velocity_gain: float = 0.5


@dataclass(frozen=True)
class AircraftConfig:
    """One supported aircraft: JSBSim model, trim point, limits, authority, gains, point mass.

    ``span_m`` is the wing span of the JSBSim model (its ``metrics/bw-ft``): the unit in which
    formation errors and separations are also given (close-formation benefit is lost at about
    10 % of it); 0 means not given. ``model_note`` says what the JSBSim model carries that is
    a property of that model rather than of the airframe class (printed with its results).
    """

    name: str
    model: str
    trim: TrimSpec
    limits: LimitsSpec
    authority: AuthoritySpec
    gains: GainsSpec
    leader: LeaderSpec = LeaderSpec()
    pointmass: PointMassSpec = PointMassSpec()
    span_m: float = 0.0
    model_note: str = ""
