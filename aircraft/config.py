"""Per-aircraft configuration (one TOML per supported aircraft beside this file).

The dataclasses are plain data; :func:`validation.loop.scenario.load_aircraft` reads and checks the
TOML. ``[authority]``, ``[gains]``, ``[stall]`` and ``[pointmass]`` (the parameters of the
Appendix A point-mass twin, :mod:`aircraft.pointmass`) come from ``wingman identify NAME
--write``, which measures them on the JSBSim model at the trim point and the ``[loading]`` (see
that module).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class TrimSpec:
    """Cruise trim point: the leader's speed (true airspeed) and altitude for this aircraft.

    ``solver`` is how JSBSim's model is trimmed (:class:`aircraft.adapter.JSBSimAircraft`):
    ``jsbsim`` (JSBSim's own trim) or ``newton`` (all controls at once, for a model whose
    cross-coupled controls defeat JSBSim's one-control-per-axis iteration).
    """

    speed_mps: float
    altitude_m: float
    mixture: float = 1.0
    solver: Literal["jsbsim", "newton"] = "jsbsim"


@dataclass(frozen=True)
class LimitsSpec:
    """Envelope: protection limits (commands are clipped) and failure limits (the run ends).

    Speeds are calibrated airspeeds, as flight manuals state them (``*_cas_mps``); the
    protection band also as true airspeed at the trim altitude (``speed_min_mps``,
    ``speed_max_mps``: derived by the loader from the ISA, never written in a file). The stall
    limits come from the airframe (:class:`StallSpec`, ``wingman identify``). The protections
    rank alpha and structure (``alpha_max_deg``, ``load_factor_max``) above the speed band above
    the path angles (``climb_max_deg``, ``dive_max_deg``), in the inner loops
    (:mod:`aircraft.inner_loops`) and the point mass alike.
    """

    bank_max_deg: float
    load_factor_max: float
    load_factor_min: float
    alpha_max_deg: float
    speed_min_cas_mps: float
    speed_max_cas_mps: float
    climb_max_deg: float
    dive_max_deg: float
    vne_cas_mps: float
    fail_load_factor: float
    fail_bank_deg: float
    floor_agl_m: float
    speed_min_mps: float = 0.0
    speed_max_mps: float = 0.0


@dataclass(frozen=True)
class StallSpec:
    """The stall of the airframe, measured on JSBSim by ``wingman identify`` (``[stall]``).

    Attributes
    ----------
    alpha_deg : float
        Stall angle of attack: the maximum of the lift curve (JSBSim's aerodynamics swept in
        angle of attack with the motion held, the elevator at trim).
    cl_max : float
        The lift coefficient there.
    speed_1g_cas_mps : float
        The 1-g stall speed at ``weight_n`` (calibrated, taken as equivalent airspeed):
        ``sqrt(2 W / (rho0 S CL_max))``; at load factor ``n`` and weight ``W`` the stall speed
        is ``speed_1g_cas_mps sqrt(n W / weight_n)``.
    weight_n : float
        Weight of the identification (mass times the apparent gravity).
    slowest_trim_cas_mps : float
        The slowest level flight JSBSim trims at the trim altitude, power as needed (a
        cross-check of the stall speed).
    limited_by : str
        What ends that trim: ``lift`` (its alpha near the stall alpha), ``power`` (full
        throttle: the back side of the power curve), ``elevator`` (the elevator's travel) or
        ``trim`` (JSBSim's trim stops converging first).
    """

    alpha_deg: float = 0.0
    cl_max: float = 0.0
    speed_1g_cas_mps: float = 0.0
    weight_n: float = 0.0
    slowest_trim_cas_mps: float = 0.0
    limited_by: str = ""

    @property
    def identified(self) -> bool:
        """Whether the table holds an identification."""
        return self.alpha_deg > 0 and self.speed_1g_cas_mps > 0 and self.weight_n > 0


@dataclass(frozen=True)
class LoadingSpec:
    """The aircraft's loading (``[loading]``), set through the JSBSim model's masses and tanks.

    ``payload_kg`` replaces the weights of the model's point masses (``inertia/pointmass-
    weight-lbs[i]``, in the model's order: the stations fix the centre of gravity) and
    ``fuel_kg`` the contents of its tanks (``propulsion/tank[i]/contents-lbs``); empty keeps the
    model's own. ``mass_kg`` is the resulting gross mass (checked against JSBSim's when the
    aircraft is built) and ``source`` says where the operating weight comes from.
    """

    mass_kg: float = 0.0
    payload_kg: tuple[float, ...] = ()
    fuel_kg: tuple[float, ...] = ()
    source: str = ""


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
    alpha_p: float = 0.0  # elevator per rad of (lead) alpha beyond the protection alpha


@dataclass(frozen=True)
class PointMassSpec:
    """Parameters of the Appendix A point-mass twin, identified from the JSBSim airframe.

    Every value comes from :func:`aircraft.identify.identify_pointmass` at the aircraft's
    ``[loading]``; the defaults (zeros, empty tables) mean "not identified", which the
    point-mass plant refuses. Forces are in the wind axes of the air-relative velocity
    (Appendix A, Eq. A1-A4): thrust along it, drag against it, lift normal to it. The density is
    the ISA's at each aircraft's height (:mod:`aircraft.atmosphere`), gravity the apparent
    gravity of the rotating Earth (:mod:`aircraft.earth`).

    Attributes
    ----------
    altitude_m : float
        Altitude of the trims the aerodynamic coefficients come from (the trim altitude).
    mass_kg, wing_area_m2 : float
        JSBSim's mass at the loading, and the reference wing area.
    drag_cl, drag_cd : tuple of float
        The 1-g drag polar: JSBSim's drag coefficient of level flight at each lift coefficient
        ``CL_W = W / (q S)``, level trims from the slowest level flight to the top speed
        (linear in between; JSBSim's polar is not parabolic: its drag has a dip near 42 m/s
        on the c172p that a parabola misses by 6 %).
    cd0, k_induced : float
        The parabola ``CD = cd0 + k_induced CL^2`` fitted on the same trims: the polar beyond
        the table's ends (shifted to meet it there), and the report's summary.
    k_turn : float
        Induced drag of lift away from the weight ``W``, fitted on coordinated level turns at
        the trim speed: the drag is ``q S CD_1g(CL_W) + k_turn (L^2 - W^2) / (q S)`` (in JSBSim
        a turn's lift costs less drag than the same lift coefficient in slower level flight).
    cl0, cl_alpha_per_rad : float
        Lift curve ``CL = cl0 + cl_alpha_per_rad * alpha`` (body angle of attack) at trim.
    cl_alpha_max : float
        ``CL`` at the protection angle of attack ``limits.alpha_max_deg`` (from the fit).
    thrust_altitudes_m, thrust_speeds_mps, thrust_throttles : tuple of float
        Grid of the thrust map: altitudes across the scenarios' range, true airspeeds from the
        band's floor to the airframe's top speed, normalised throttle.
    thrust_n : tuple of tuple of float
        Steady thrust (N) along the wind axis, one row per altitude and speed (altitude-major:
        row ``i * len(speeds) + j`` is altitude ``i``, speed ``j``), one column per throttle;
        linear in between, held outside.
    tau_engine_s : float
        First-order time constant of the thrust after a throttle step (engine and propeller,
        motion held); the point mass's throttle loop is the JSBSim system's.
    tau_thrust_s, tau_load_s, tau_bank_s : float
        First-order time constants of the closed inner loops' along-track specific force (a
        record: the point mass flies the throttle loop and the engine lag instead),
        load-factor (the point mass lags its lift coefficient) and bank channels.
    delay_thrust_s, delay_load_s, delay_bank_s : float
        Dead time of each channel fitted with its time constant.
    sustained_along_track_max_mps2, sustained_along_track_min_mps2 : float
        ``(T - D)/m`` at full throttle and idle with the trim speed held (informational: the
        protection uses ``[authority]``, as the JSBSim inner loops do).
    climb_rate_max_mps : float
        Best sustained climb rate at the trim speed (full throttle) at the trim altitude.
    top_speed_mps : float
        Fastest level trim at full throttle at the trim altitude (true airspeed).
    """

    altitude_m: float = 0.0
    mass_kg: float = 0.0
    wing_area_m2: float = 0.0
    drag_cl: tuple[float, ...] = ()
    drag_cd: tuple[float, ...] = ()
    cd0: float = 0.0
    k_induced: float = 0.0
    k_turn: float = 0.0
    cl0: float = 0.0
    cl_alpha_per_rad: float = 0.0
    cl_alpha_max: float = 0.0
    thrust_altitudes_m: tuple[float, ...] = ()
    thrust_speeds_mps: tuple[float, ...] = ()
    thrust_throttles: tuple[float, ...] = ()
    thrust_n: tuple[tuple[float, ...], ...] = ()
    tau_engine_s: float = 0.0
    tau_thrust_s: float = 0.0
    tau_load_s: float = 0.0
    tau_bank_s: float = 0.0
    delay_thrust_s: float = 0.0
    delay_load_s: float = 0.0
    delay_bank_s: float = 0.0
    sustained_along_track_max_mps2: float = 0.0
    sustained_along_track_min_mps2: float = 0.0
    climb_rate_max_mps: float = 0.0
    top_speed_mps: float = 0.0

    @property
    def identified(self) -> bool:
        """Whether the table holds an identification (``wingman identify NAME --write``)."""
        return self.mass_kg > 0 and len(self.thrust_n) > 0

    def cd_1g(self, cl_w):
        """The 1-g drag coefficient at the weight's lift coefficient (the table, then parabola)."""
        import numpy as np

        cl = np.asarray(cl_w, float)
        par = self.cd0 + self.k_induced * cl * cl
        if len(self.drag_cl) < 2:
            return par
        x, y = np.asarray(self.drag_cl), np.asarray(self.drag_cd)
        lo = y[0] - (self.cd0 + self.k_induced * x[0] ** 2)
        hi = y[-1] - (self.cd0 + self.k_induced * x[-1] ** 2)
        inside = np.interp(cl, x, y)
        return np.where(cl < x[0], par + lo, np.where(cl > x[-1], par + hi, inside))

    def thrust_table_n(self):
        """The thrust map as an array ``(altitudes, speeds, throttles)``."""
        import numpy as np

        n_alt, n_v = len(self.thrust_altitudes_m), len(self.thrust_speeds_mps)
        return np.asarray(self.thrust_n, float).reshape(n_alt, n_v, len(self.thrust_throttles))


@dataclass(frozen=True)
class LeaderSpec:
    """The leader's own autopilot: PD tracking of its constant-velocity reference."""

    position_gain: float = 0.05
    velocity_gain: float = 0.5


@dataclass(frozen=True)
class AircraftConfig:
    """One aircraft: JSBSim model, trim, limits, authority, gains, point mass, stall, loading.

    ``span_m`` is the wing span of the JSBSim model (its ``metrics/bw-ft``): the unit in which
    formation errors and separations are also given (close-formation benefit is lost at about
    10 % of it); 0 means not given. ``model_note`` says what the JSBSim model carries that is
    a property of that model rather than of the airframe class (printed with its results).
    ``validate`` says whether ``wingman validate`` flies it by default (``--aircraft NAME``
    flies it either way): an airframe whose column would cost more than the full set's time
    budget is kept out of the default set.
    """

    name: str
    model: str
    trim: TrimSpec
    limits: LimitsSpec
    authority: AuthoritySpec
    gains: GainsSpec
    leader: LeaderSpec = LeaderSpec()
    pointmass: PointMassSpec = PointMassSpec()
    stall: StallSpec = StallSpec()
    loading: LoadingSpec = LoadingSpec()
    span_m: float = 0.0
    model_note: str = ""
    validate: bool = True
