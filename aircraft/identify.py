"""Identify an aircraft from its JSBSim model (repeatable procedure, no hand-typed numbers).

``wingman identify NAME [--write]`` trims ``aircraft/NAME.toml`` at its trim point in JSBSim,
at the ``[loading]`` of the file (JSBSim's point masses and tanks) and with the apparent gravity
of the rotating Earth (:mod:`aircraft.earth`: every weight is the mass times its vertical part).

**Stall** (:func:`measure_stall`, the ``[stall]`` table): JSBSim's lift coefficient swept in
angle of attack at the trim speed with the motion held and the elevator at trim, each alpha on
two flight-path angles so that JSBSim's ``alpha_dot`` lift term is extrapolated away (a steady
lift curve); the stall alpha and ``CL_max`` are its first maximum, the 1-g stall speed
``sqrt(2 W / (rho0 S CL_max))`` (equivalent airspeed, taken as calibrated), cross-checked by the
slowest level flight JSBSim trims at the trim altitude (and what ends it: power, lift, elevator).

**Authority and gains** (the JSBSim inner loops), with open-loop steps from trim:

* along-track authority: the along-track specific force ``(T - D)/m`` 3 s after a step to full
  throttle and to idle (elevator held: mid-transient, see the sustained figures below);
* throttle sensitivity ``k_t`` (m/s^2 per unit throttle, from the full-throttle step);
* roll sensitivity ``k_a``: roll rate 0.5 s after aileron steps of +-0.05, per unit aileron;
* load sensitivity ``k_e`` and alpha sensitivity ``k_ea``: ``Nz`` and alpha 0.5 s after
  elevator steps of +-0.1, per unit.

Lateral and vertical authority follow from the protection limits: ``g tan(phi_max)``,
``(n_max - 1) g`` and ``(1 - n_min) g``. The gains are then set by fixed rules that give each
loop a chosen bandwidth: bank ``1.5 / k_a`` (1.5 rad/s), roll damping ``0.3 / k_a``, load factor
``0.15 / |k_e|`` proportional and ``2.0 / |k_e|`` integral, pitch damping ``0.5 / |k_e|``,
the alpha limiter ``4 / |k_ea|`` (elevator per rad of alpha beyond the protection alpha),
throttle feed-forward ``1 / k_t`` with ``3 / k_t`` proportional and ``1 / k_t`` integral on the
along-track error (the proportional loop gain held within what the engine's lag over one
control period ``T`` allows, ``0.5 / (1 - exp(-T / tau_engine))``: 33-44 for the piston
engines, 1.23 for the Aerosonde's electric motor, whose thrust follows in 0.03 s), and a slow
integral (``LIFT_I_PER_S``) on the measured lift-vector error.
Finally the closed inner loops, flying east, get an acceleration step on each axis (1 m/s^2;
along track half the thrust authority); the slowest 63 % rise time is written as ``lag_s``
(the inner-loop lag the gap decomposition uses).

**Point mass** (Appendix A, Eq. A1-A4; :func:`identify_pointmass`, the ``[pointmass]`` table):

* mass and wing area: JSBSim's ``inertia/mass-slugs`` and ``metrics/Sw-sqft`` at trim (the
  density is the ISA's at each aircraft's height, :mod:`aircraft.atmosphere`);
* thrust map ``T(throttle, V, h)`` at ``MAP_ALTITUDE_OFFSETS_M`` around the trim altitude and
  ``N_MAP_SPEEDS`` true airspeeds from the slowest level flight to ``MAP_TOP_SPEED_MARGIN``
  times the top speed: the running engine placed there (``run_ic``) at the alpha of level
  flight, its motion held (JSBSim's integrators off, engine and propeller running) and the
  throttle set to each of ``N_THROTTLES`` values until the propeller has settled; the table
  holds the propulsion force along the wind axis, ``T cos(alpha)``;
* 1-g drag polar: JSBSim's drag coefficient of ``N_POLAR_SPEEDS`` level trims from the slowest
  level flight to the top speed, as a table in ``CL`` (and the parabola ``CD0 + k CL^2``
  fitted on it, for beyond its ends); ``CL`` of the whole normal force, aerodynamic lift plus
  ``T sin(alpha)``, as the point mass uses it;
* induced drag of turns ``k_turn``: level coordinated turns at the trim speed (JSBSim's
  ``tTurn`` trim, ``TURN_BANKS_DEG``), the drag each adds over level flight against the lift
  it adds (:func:`fit_turn_drag`);
* lift curve: level trims below the band down to the speed whose trim angle of attack reaches
  ``limits.alpha_max_deg`` give ``CL`` at the protection alpha (measured, interpolated between
  trims); the point mass uses the line through the trim point and that point, and the report
  gives the least-squares slope over the band beside it;
* engine: a throttle step to full with the motion held, a first-order lag fitted to the
  thrust (:func:`engine_lag`);
* channel lags: the closed inner loops (the JSBSim system, as flown) get an acceleration step on
  each axis; each channel's command and response are logged (along-track specific force
  ``wingman/a-t-c-mps2`` -> ``wingman/a-t-meas-mps2``; load factor ``wingman/n-cmd`` -> ``Nz``;
  bank ``wingman/phi-cmd-rad`` -> ``phi``) and a first-order lag with dead time, driven by the
  logged command, is fitted by least squares over the first ``LAG_FIT_S`` seconds (a fit, not
  a 63 % first hit: the logged command includes what the envelope protection did to it);
* sustained authority: ``(T - D)/m`` with the trim speed held, at full throttle and idle, from
  the measured thrust and JSBSim's level-trim drag at the trim speed (less the induced drag the
  climb or descent saves, ``L = m g cos(gamma)``, ``a_t = g sin(gamma)``), and the best
  sustained climb rate ``V sin(gamma)`` at full throttle, cross-checked against the steepest
  climb and descent that JSBSim's own trim (``ic/gamma-deg``) still solves at the trim speed;
  and the top speed, the fastest level trim at full throttle.

:func:`write_tables` rewrites the tables it is given (by default ``[pointmass]`` only);
``--write`` rewrites ``[authority]``, ``[gains]``, ``[stall]`` and ``[pointmass]``
(:func:`write_all_tables`): they feed the JSBSim inner loops and the stored baselines.
:func:`identify` with ``authority="sustained"`` puts the sustained along-track authority into
the returned configuration.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.optimize import minimize_scalar
from wingman.aircraft.adapter import JSBSimAircraft
from wingman.aircraft.atmosphere import RHO0_KGPM3, isa_density_kgpm3
from wingman.aircraft.config import (
    AircraftConfig,
    AuthoritySpec,
    GainsSpec,
    PointMassSpec,
    StallSpec,
)
from wingman.aircraft.earth import G0_MPS2
from wingman.aircraft.envelope import TrimFailureError
from wingman.aircraft.inner_loops import ALPHA_LIMITER_GAIN, system_parameters
from wingman.aircraft.inversion import path_matrix, to_path

FDM_DT_S = 1.0 / 120.0
CONTROL_DT_S = 1.0 / 60.0
LAT_RAD, LON_RAD = math.radians(47.0), math.radians(8.0)
STEP_MPS2 = 1.0
ELEVATOR_STEP = 0.1
LIFT_I_PER_S = 0.1
THRUST_LOOP_GAIN = 3.0  # throttle P: along-track loop gain (x 1 / k_t) ...
THRUST_LOOP_MARGIN = 0.5  # ... at most this over the share of a step the engine makes in a period
N_SPEEDS = 7  # polar: speeds across the band
N_MAP_SPEEDS = 9  # thrust map: speeds from the slowest level flight to past the top speed
N_POLAR_SPEEDS = 17  # the 1-g drag polar: level trims from the slowest to the top speed
N_THROTTLES = 21  # thrust map: throttle 0, 0.05, ..., 1
SETTLE_CHUNK_S = 1.0  # propeller settling: run in chunks of this length ...
SETTLE_TOL_N = 0.2  # ... until the thrust changes by less than this over one chunk
SETTLE_MAX_S = 40.0
ALPHA_SEARCH_STEP_MPS = 1.0  # trims below the band, to reach the protection alpha
LAG_STEP_S = 6.0  # length of the closed-loop steps of the lag fit
LAG_FIT_S = 3.0  # fit window of the channel lags
LAG_MAX_DELAY_S = 0.6
MAP_ALTITUDE_OFFSETS_M = (-500.0, 0.0, 500.0)  # thrust map: around the trim altitude
MAP_TOP_SPEED_MARGIN = 1.1  # thrust map up to this x the top speed (dives go faster)
ENGINE_FIT_S = 6.0  # throttle step of the engine lag
TOP_SPEED_STEP_MPS = 2.0  # top speed: coarse step ...
TOP_SPEED_BISECTIONS = 6  # ... then bisection
STALL_ALPHAS_DEG = tuple(0.5 * i for i in range(61))  # lift-curve sweep, 0-30 deg
STALL_SEARCH_STEP_MPS = 1.0  # slowest level trim: coarse step ...
STALL_SEARCH_BISECTIONS = 6  # ... then bisection
STALL_ALPHA_NEAR_DEG = 1.5  # a slowest trim this close to the stall alpha is lift-limited
TURN_BANKS_DEG = (20.0, 30.0)  # level turns of k_turn at the trim speed (the formation's banks)
GAMMA_SEARCH_STEP_RAD = math.radians(1.0)  # trimmed-climb cross-check: coarse step ...
GAMMA_SEARCH_BISECTIONS = 7  # ... then bisection between the last trim and the first failure


class SpeedOutOfBandError(TrimFailureError, ValueError):
    """A speed outside the aircraft's protected band ``[limits] speed_min_mps..speed_max_mps``.

    Both a :class:`~aircraft.envelope.TrimFailureError` (no trim is attempted there: the CLI
    exits 2 on it) and a ``ValueError`` (a bad argument).
    """

    def __init__(self, aircraft: str, altitude_m: float, speed_mps: float, band: tuple) -> None:
        Exception.__init__(
            self,
            f"{aircraft} at {altitude_m:.0f} m: speed {speed_mps:.1f} m/s is outside the band "
            f"{band[0]:.1f}..{band[1]:.1f} m/s of its [limits]",
        )
        self.aircraft, self.altitude_m, self.speed_mps = aircraft, altitude_m, speed_mps


def _trimmed(config: AircraftConfig, seed: int = 1) -> JSBSimAircraft:
    return _trimmed_at(config, config.trim.speed_mps, seed=seed)


def _path_force(ac: JSBSimAircraft) -> tuple[float, float, float]:
    s = ac.state
    return to_path(path_matrix(s.v_enu_mps), s.specific_force_enu_mps2)


def _open_loop(
    config: AircraftConfig, control: str, delta: float, seconds: float
) -> JSBSimAircraft:
    """A trimmed aircraft after an open-loop step of one control; closed, its state read."""
    ac = _trimmed(config)
    c = dict(ac.trim_controls)
    c[control] = min(1.0, max(0.0 if control == "throttle" else -1.0, c[control] + delta))
    ac.write_controls(**c)
    ac.run(round(seconds / FDM_DT_S))
    ac.read()
    ac.close()
    return ac


def measure_authority(config: AircraftConfig) -> tuple[AuthoritySpec, dict[str, float]]:
    """Open-loop steps at trim: authority and the sensitivities the gain rules need."""
    ac = _trimmed(config)
    thr0, g = ac.trim_controls["throttle"], G0_MPS2
    ac.close()
    full = _path_force(_open_loop(config, "throttle", 1.0, 3.0))[0]
    idle = _path_force(_open_loop(config, "throttle", -1.0, 3.0))[0]
    k_t = full / max(1e-3, 1.0 - thr0)
    # Symmetric steps large enough to pass actuator hysteresis (the c172x elevator has 3 deg).
    k_a = (
        _open_loop(config, "aileron", 0.05, 0.5).state.p_rad_s
        - _open_loop(config, "aileron", -0.05, 0.5).state.p_rad_s
    ) / 0.1
    up = _open_loop(config, "elevator", ELEVATOR_STEP, 0.5).state
    down = _open_loop(config, "elevator", -ELEVATOR_STEP, 0.5).state
    k_e = (up.load_factor - down.load_factor) / (2 * ELEVATOR_STEP)
    k_ea = (up.alpha_rad - down.alpha_rad) / (2 * ELEVATOR_STEP)
    lim = config.limits
    auth = AuthoritySpec(
        along_track_max_mps2=round(float(full), 3),
        along_track_min_mps2=round(float(idle), 3),
        lateral_mps2=round(g * math.tan(math.radians(lim.bank_max_deg)), 3),
        vertical_up_mps2=round((lim.load_factor_max - 1.0) * g, 3),
        vertical_down_mps2=round((1.0 - lim.load_factor_min) * g, 3),
    )
    return auth, {"k_t": k_t, "k_a": k_a, "k_e": k_e, "k_ea": k_ea}


def gains_from(sens: dict[str, float], lag_s: float = 0.0, tau_engine_s: float = 0.0) -> GainsSpec:
    """Inner-loop gains from the identified sensitivities (the rules of the module docstring).

    ``tau_engine_s`` (the engine's first-order lag; 0: not known) bounds the throttle's
    proportional loop gain: the inner loops see the thrust one control period late, and a fast
    engine with the gain of a slow one limit-cycles.
    """
    k_t, k_a, k_e = float(sens["k_t"]), float(sens["k_a"]), abs(float(sens["k_e"]))
    thrust_loop = THRUST_LOOP_GAIN
    if tau_engine_s > 0:
        settled = 1.0 - math.exp(-CONTROL_DT_S / tau_engine_s)  # of a step, in one period
        thrust_loop = min(thrust_loop, THRUST_LOOP_MARGIN / settled)
    return GainsSpec(
        bank_p=round(1.5 / k_a, 4),
        roll_rate_d=round(0.3 / k_a, 4),
        load_p=round(0.15 / k_e, 4),
        load_i=round(2.0 / k_e, 4),
        pitch_rate_d=round(0.5 / k_e, 4),
        thrust_ff=round(1.0 / k_t, 4),
        thrust_p=round(thrust_loop / k_t, 4),
        thrust_i=round(1.0 / k_t, 4),
        sideslip_p=2.0,
        lift_i=LIFT_I_PER_S,
        lag_s=lag_s,
        alpha_p=round(ALPHA_LIMITER_GAIN / abs(float(sens["k_ea"])), 4) if "k_ea" in sens else 0.0,
    )


def acceleration_step(
    config: AircraftConfig, axis: int, step_mps2: float = STEP_MPS2, seconds: float = 6.0
) -> tuple[np.ndarray, np.ndarray]:
    """Closed inner loops, trimmed flying east: step of ``step_mps2`` on ENU ``axis`` at t = 0.

    Returns the time (s) and the achieved acceleration on that axis (m/s^2), sampled at the
    control period.
    """
    ac = _trimmed(config)
    ac.engage_inner_loops(
        system_parameters(config, ac.trim_controls, CONTROL_DT_S, ac.gravity, ac.mass_kg)
    )
    steps = round(CONTROL_DT_S / FDM_DT_S)
    u = [0.0, 0.0, 0.0]
    u[axis] = step_mps2
    out = []
    for _ in range(round(seconds / CONTROL_DT_S)):
        ac.command(*u)
        ac.run(steps)
        s = ac.read()
        g_app = ac.gravity.at(s.v_enu_mps, s.gravitation_mps2)
        out.append(s.specific_force_enu_mps2[axis] + g_app[axis])
    ac.close()
    return CONTROL_DT_S * np.arange(1, len(out) + 1), np.array(out)


def step_size_mps2(config: AircraftConfig, axis: int) -> float:
    """Step used on each ENU axis: ``STEP_MPS2``, or half the thrust authority along track."""
    if axis == 0:
        return min(STEP_MPS2, 0.5 * config.authority.along_track_max_mps2)
    return STEP_MPS2


def rise_time_s(t_s: np.ndarray, achieved: np.ndarray, target: float) -> float:
    """First time the achieved value reaches 63 % of the target (inf if never)."""
    hit = (
        np.flatnonzero(achieved >= 0.63 * target)
        if target > 0
        else np.flatnonzero(achieved <= 0.63 * target)
    )
    return float(t_s[hit[0]]) if hit.size else math.inf


def _trimmed_at(
    config: AircraftConfig,
    speed_mps: float,
    gamma_rad: float = 0.0,
    altitude_m: float | None = None,
    seed: int = 1,
    bank_rad: float = 0.0,
) -> JSBSimAircraft:
    """A fresh aircraft at its ``[loading]``, trimmed flying east at a speed and path angle.

    At ``altitude_m`` (the trim altitude by default). Raises
    :class:`~aircraft.envelope.TrimFailureError` when JSBSim cannot trim it there.
    """
    t = config.trim
    return JSBSimAircraft(
        config.model,
        FDM_DT_S,
        LAT_RAD,
        LON_RAD,
        t.altitude_m if altitude_m is None else altitude_m,
        speed_mps,
        math.radians(90.0),
        t.mixture,
        seed,
        config.loading,
        gamma_rad,
        bank_rad=bank_rad,
        trim_solver=t.solver,
    )


def weight_n(ac: JSBSimAircraft) -> float:
    """Weight the wing carries in level flight: mass times the vertical apparent gravity."""
    return ac.mass_kg * -ac.gravity.at(ac.state.v_enu_mps)[2]


def check_speed(config: AircraftConfig, speed_mps: float) -> None:
    """Raise :class:`SpeedOutOfBandError` unless ``speed_mps`` is inside the protected band."""
    lim = config.limits
    if not lim.speed_min_mps <= speed_mps <= lim.speed_max_mps:
        raise SpeedOutOfBandError(
            config.name,
            config.trim.altitude_m,
            speed_mps,
            (lim.speed_min_mps, lim.speed_max_mps),
        )


def trim_point(
    config: AircraftConfig,
    speed_mps: float,
    gamma_rad: float = 0.0,
    in_band: bool = True,
    altitude_m: float | None = None,
    bank_rad: float = 0.0,
) -> dict[str, float]:
    """JSBSim's trim at a speed and flight-path angle (trim altitude): forces and coefficients.

    Parameters
    ----------
    config : AircraftConfig
        The aircraft.
    speed_mps : float
        True airspeed of the trim.
    gamma_rad : float, optional
        Flight-path angle (``ic/gamma-deg``; JSBSim's full trim solves throttle, pitch and alpha).
    in_band : bool, optional
        Require ``speed_mps`` inside the protected speed band (the identification's trims
        below the band, toward the protection alpha, pass False).
    altitude_m : float, optional
        Altitude of the trim (the trim altitude by default).
    bank_rad : float, optional
        Bank of a level coordinated turn (JSBSim's ``tTurn`` trim).

    Returns
    -------
    dict
        :meth:`~aircraft.adapter.JSBSimAircraft.forces` plus ``thrust_wind_n`` (``T cos alpha``),
        ``normal_n`` (lift plus ``T sin alpha``), ``cl`` (of the normal force), ``cd`` and
        ``weight_n``.

    Raises
    ------
    SpeedOutOfBandError
        ``in_band`` and the speed is outside the band.
    TrimFailureError
        JSBSim cannot trim the aircraft there.
    """
    if in_band:
        check_speed(config, speed_mps)
    ac = _trimmed_at(config, speed_mps, gamma_rad, altitude_m, bank_rad=bank_rad)
    try:
        f = ac.forces()
        f["weight_n"] = weight_n(ac)
        f["gravity_mps2"] = f["weight_n"] / f["mass_kg"]
        f["cas_mps"] = ac.state.cas_mps
        f["elevator"] = ac.trim_controls["elevator"]
    finally:
        ac.close()
    return _with_coefficients(f)


def _with_coefficients(f: dict[str, float]) -> dict[str, float]:
    ca, sa = math.cos(f["alpha_rad"]), math.sin(f["alpha_rad"])
    f["thrust_wind_n"] = f["thrust_n"] * ca
    f["normal_n"] = f["lift_n"] + f["thrust_n"] * sa
    qs = f["qbar_pa"] * f["wing_area_m2"]
    f["cl"], f["cd"] = f["normal_n"] / qs, f["drag_n"] / qs
    return f


def band_speeds(config: AircraftConfig, n: int = N_SPEEDS) -> np.ndarray:
    """``n`` speeds evenly across the protected band, and the trim speed (the grid)."""
    lim = config.limits
    grid = np.linspace(lim.speed_min_mps, lim.speed_max_mps, n)
    return np.unique(np.round(np.append(grid, config.trim.speed_mps), 6))


def measure_thrust_map(
    config: AircraftConfig,
    speeds_mps: np.ndarray,
    throttles: np.ndarray,
    altitude_m: float | None = None,
    alpha_of=None,
) -> np.ndarray:
    """Steady thrust along the wind axis (N), ``(len(speeds), len(throttles))``, at an altitude.

    The aircraft, trimmed at its trim point with the engine running, is placed at each speed
    and the altitude (:meth:`~aircraft.adapter.JSBSimAircraft.place`, at the angle of attack
    ``alpha_of(speed, altitude)`` of level flight there, 0 if not given), its motion is held
    (:meth:`~aircraft.adapter.JSBSimAircraft.hold_motion`: airspeed, alpha and altitude stay
    put, engine and propeller run) and each throttle is held until the propeller has settled
    (thrust change under ``SETTLE_TOL_N`` over ``SETTLE_CHUNK_S``). The propeller's thrust
    depends on the airspeed, the air and the throttle, not on whether the flight there could be
    trimmed: the map reaches past the top speed and below the slowest level flight.
    """
    h = config.trim.altitude_m if altitude_m is None else altitude_m
    table = np.empty((len(speeds_mps), len(throttles)))
    chunk = round(SETTLE_CHUNK_S / FDM_DT_S)
    ac = _trimmed(config)
    try:
        for i, v in enumerate(speeds_mps):
            alpha = alpha_of(float(v), h) if alpha_of is not None else 0.0
            ac.place(h, float(v), alpha)
            ac.hold_motion()
            controls = dict(ac.trim_controls)
            cos_alpha = math.cos(alpha)
            for j, throttle in enumerate(throttles):
                controls["throttle"] = float(throttle)
                ac.write_controls(**controls)
                last = ac.forces()["thrust_n"]
                for _ in range(round(SETTLE_MAX_S / SETTLE_CHUNK_S)):
                    ac.run(chunk)
                    now = ac.forces()["thrust_n"]
                    if abs(now - last) < SETTLE_TOL_N:
                        break
                    last = now
                table[i, j] = now * cos_alpha
    finally:
        ac.close()
    return table


def engine_lag(config: AircraftConfig) -> dict[str, float]:
    """First-order time constant of the thrust after a throttle step, the motion held.

    Trimmed level at the trim speed and altitude, motion held, the throttle steps from its trim
    value to full; a first-order lag (with dead time) is fitted to the thrust over
    ``ENGINE_FIT_S`` (:func:`fit_lag`, the command the settled thrust). Returns ``tau_s``,
    ``delay_s``, ``rms`` and the 63 % time ``t63_s``.
    """
    ac = _trimmed(config)
    try:
        ac.hold_motion()
        controls = dict(ac.trim_controls)
        start = ac.forces()["thrust_n"]
        controls["throttle"] = 1.0
        ac.write_controls(**controls)
        steps = round(CONTROL_DT_S / FDM_DT_S)
        log = []
        for _ in range(round(ENGINE_FIT_S / CONTROL_DT_S)):
            ac.run(steps)
            log.append(ac.forces()["thrust_n"])
    finally:
        ac.close()
    thrust = np.array(log)
    final = thrust[-1]
    tau, delay, rms = fit_lag(np.full(len(thrust), final), thrust, start, CONTROL_DT_S)
    hit = np.flatnonzero((thrust - start) >= 0.63 * (final - start))
    t63 = float((hit[0] + 1) * CONTROL_DT_S) if hit.size else math.inf
    return {"tau_s": tau, "delay_s": delay, "rms": rms, "t63_s": t63}


def top_speed_mps(config: AircraftConfig, altitude_m: float | None = None) -> float:
    """Fastest level flight JSBSim trims at full throttle or less (true airspeed).

    Steps up from the trim speed by ``TOP_SPEED_STEP_MPS`` until the level trim fails (the
    throttle it needs passes full), then bisects ``TOP_SPEED_BISECTIONS`` times.
    """
    good, bad = config.trim.speed_mps, None
    while bad is None and good < 3 * config.trim.speed_mps:
        try:
            trim_point(config, good + TOP_SPEED_STEP_MPS, in_band=False, altitude_m=altitude_m)
            good += TOP_SPEED_STEP_MPS
        except TrimFailureError:
            bad = good + TOP_SPEED_STEP_MPS
    for _ in range(TOP_SPEED_BISECTIONS if bad is not None else 0):
        mid = 0.5 * (good + bad)
        try:
            trim_point(config, mid, in_band=False, altitude_m=altitude_m)
            good = mid
        except TrimFailureError:
            bad = mid
    return good


def lift_curve(config: AircraftConfig, alphas_deg: np.ndarray) -> np.ndarray:
    """JSBSim's lift coefficient at angles of attack, the elevator at trim (``(n,)``).

    The trimmed aircraft is re-initialised at each alpha at the trim speed with the motion
    held (:meth:`~aircraft.adapter.JSBSimAircraft.lift_coefficient_at`); the forces are not in
    balance there, so JSBSim's ``alpha_dot`` and its lift term are not zero: each alpha is
    evaluated on two flight-path angles (two ``alpha_dot``) and the lift extrapolated to
    ``alpha_dot = 0`` (a steady lift curve, as a slow stall entry at a knot a second measures).
    """
    ac = _trimmed(config)
    v = config.trim.speed_mps
    out = []
    try:
        for a in np.radians(alphas_deg):
            c1, d1 = ac.lift_coefficient_at(float(a), v, 0.0)
            c2, d2 = ac.lift_coefficient_at(float(a), v, math.radians(-60.0))
            out.append(c1 - (c2 - c1) / (d2 - d1) * d1 if d2 != d1 else c1)
    finally:
        ac.close()
    return np.array(out)


def slowest_level_trim(config: AircraftConfig) -> dict[str, float]:
    """The slowest level flight JSBSim trims at the trim altitude (power as needed).

    Steps down from the band's floor by ``STALL_SEARCH_STEP_MPS`` until the trim fails, then
    bisects ``STALL_SEARCH_BISECTIONS`` times; returns that :func:`trim_point`.
    """
    v = config.limits.speed_min_mps
    good = trim_point(config, v, in_band=False)
    bad = None
    while bad is None and v > STALL_SEARCH_STEP_MPS:
        try:
            good = trim_point(config, v - STALL_SEARCH_STEP_MPS, in_band=False)
            v -= STALL_SEARCH_STEP_MPS
        except TrimFailureError:
            bad = v - STALL_SEARCH_STEP_MPS
    for _ in range(STALL_SEARCH_BISECTIONS if bad is not None else 0):
        mid = 0.5 * (v + bad)
        try:
            good, v = trim_point(config, mid, in_band=False), mid
        except TrimFailureError:
            bad = mid
    return good


def measure_stall(config: AircraftConfig) -> tuple[StallSpec, dict]:
    """The airframe's stall: the lift curve's maximum and the 1-g stall speed (``[stall]``).

    The stall alpha and ``CL_max`` are the first maximum of :func:`lift_curve` (a 0.5 deg grid over
    ``STALL_ALPHAS_DEG``, refined by a parabola through the three points around it); the 1-g
    stall speed ``sqrt(2 W / (rho0 S CL_max))`` (equivalent airspeed) at the loading's weight,
    cross-checked by :func:`slowest_level_trim`. What ends that trim is ``power`` at full
    throttle, ``lift`` when its alpha is within ``STALL_ALPHA_NEAR_DEG`` of the stall alpha,
    ``elevator`` when the elevator is within 5 % of its travel, ``trim`` otherwise (JSBSim's
    trim stops converging first).
    """
    alphas = np.asarray(STALL_ALPHAS_DEG, float)
    cl = lift_curve(config, alphas)
    peaks = np.flatnonzero((cl[1:-1] >= cl[:-2]) & (cl[1:-1] > cl[2:])) + 1
    i = int(peaks[0]) if peaks.size else int(np.argmax(cl))  # the first maximum: the stall
    alpha_stall, cl_max = float(alphas[i]), float(cl[i])
    if 0 < i < len(cl) - 1:  # vertex of the parabola through the three points
        y0, y1, y2 = cl[i - 1 : i + 2]
        h = alphas[1] - alphas[0]
        shift = 0.5 * h * (y0 - y2) / (y0 - 2 * y1 + y2)
        alpha_stall = float(alphas[i] + shift)
        cl_max = float(y1 - 0.25 * (y0 - y2) * shift / h)
    slow = slowest_level_trim(config)
    slow_alpha = math.degrees(slow["alpha_rad"])
    if slow["throttle"] >= 0.98:
        limited = "power"
    elif slow_alpha >= alpha_stall - STALL_ALPHA_NEAR_DEG:
        limited = "lift"
    elif abs(slow["elevator"]) >= 0.95:
        limited = "elevator"
    else:
        limited = "trim"
    weight = slow["weight_n"]
    v_stall = math.sqrt(2.0 * weight / (RHO0_KGPM3 * slow["wing_area_m2"] * cl_max))
    spec = StallSpec(
        alpha_deg=round(alpha_stall, 2),
        cl_max=round(cl_max, 4),
        speed_1g_cas_mps=round(v_stall, 2),
        weight_n=round(weight, 1),
        slowest_trim_cas_mps=round(slow["cas_mps"], 2),
        limited_by=limited,
    )
    report = {
        "alpha_deg": alpha_stall,
        "lift_curve": {"alpha_deg": alphas.tolist(), "cl": [round(float(c), 4) for c in cl]},
        "slowest_level_trim": {
            "tas_mps": slow["airspeed_mps"],
            "cas_mps": slow["cas_mps"],
            "alpha_deg": slow_alpha,
            "elevator": slow["elevator"],
            "throttle": slow["throttle"],
        },
    }
    return spec, report


def fit_polar(points: list[dict[str, float]]) -> tuple[float, float]:
    """``CD = CD0 + k CL^2`` over trimmed points, least squares on the relative drag error.

    Relative, so that no end of the band dominates (JSBSim's polars are not parabolic over a
    whole band: the residual is in the report). Returns ``(CD0, k)``.
    """
    cl = np.array([p["cl"] for p in points])
    cd = np.array([p["cd"] for p in points])
    design = np.column_stack([np.ones_like(cl), cl**2]) / cd[:, None]
    (cd0, k), *_ = np.linalg.lstsq(design, np.ones_like(cd), rcond=None)
    return float(cd0), float(k)


def fit_turn_drag(level: dict[str, float], turns: list[dict[str, float]]) -> float:
    """``k_turn`` of :class:`~aircraft.config.PointMassSpec`: turns' drag over level flight.

    Least squares of ``D_turn - D_level = k_turn (L_turn^2 - L_level^2) / (q S)`` over the
    level coordinated turns at the trim speed (``L`` the normal force, ``D`` JSBSim's drag);
    0 when JSBSim trims no turn.
    """
    if not turns:
        return 0.0
    qs = level["qbar_pa"] * level["wing_area_m2"]
    x = np.array([(t["normal_n"] ** 2 - level["normal_n"] ** 2) / qs for t in turns])
    y = np.array([t["drag_n"] - level["drag_n"] for t in turns])
    return float(x @ y / (x @ x))


def protection_alpha_point(
    config: AircraftConfig, level: list[dict[str, float]]
) -> tuple[float, bool]:
    """``CL`` at ``limits.alpha_max_deg`` from level trims, walking down from the band.

    Trims every ``ALPHA_SEARCH_STEP_MPS`` below ``speed_min_mps`` until the trim angle of
    attack passes the protection alpha, then interpolates ``CL`` linearly in alpha between the
    two trims around it. If JSBSim stops trimming first, the last two trims are extrapolated.
    Returns ``(CL, measured)`` (``measured`` False when extrapolated).
    """
    alpha_max = math.radians(config.limits.alpha_max_deg)
    pts = sorted(level, key=lambda p: p["alpha_rad"])
    v = config.limits.speed_min_mps
    while pts[-1]["alpha_rad"] < alpha_max and v > 0.5 * config.limits.speed_min_mps:
        v -= ALPHA_SEARCH_STEP_MPS
        try:
            pts.append(trim_point(config, v, in_band=False))
        except TrimFailureError:
            break
    a, b = pts[-2], pts[-1]
    slope = (b["cl"] - a["cl"]) / (b["alpha_rad"] - a["alpha_rad"])
    measured = b["alpha_rad"] >= alpha_max
    return float(a["cl"] + slope * (alpha_max - a["alpha_rad"])), measured


def _first_order_response(
    command: np.ndarray, y0: float, tau_s: float, delay_steps: int, dt_s: float
) -> np.ndarray:
    """Exact zero-order-hold response of ``y' = (c(t - d) - y) / tau`` to a logged command."""
    decay = math.exp(-dt_s / tau_s)
    shifted = np.concatenate([np.full(delay_steps, command[0]), command])[: len(command)]
    y = np.empty(len(command))
    prev = y0
    for k, c in enumerate(shifted):
        prev = decay * prev + (1.0 - decay) * c
        y[k] = prev
    return y


def fit_lag(
    command: np.ndarray, response: np.ndarray, y0: float, dt_s: float
) -> tuple[float, float, float]:
    """Least-squares first-order lag with dead time from a logged command and response.

    ``command[k]`` is held over period ``k`` and ``response[k]`` is measured at its end. The
    dead time is searched over whole periods up to ``LAG_MAX_DELAY_S``, the time constant by
    bounded scalar minimisation for each. Returns ``(tau_s, delay_s, rms)`` with ``rms`` the
    residual relative to the response's range.
    """
    best = (math.inf, 0.0, 0)
    scale = max(1e-9, float(np.ptp(np.concatenate([[y0], response]))))
    for d in range(round(LAG_MAX_DELAY_S / dt_s) + 1):

        def cost(tau: float, d: int = d) -> float:
            r = _first_order_response(command, y0, tau, d, dt_s) - response
            return float(r @ r)

        res = minimize_scalar(cost, bounds=(0.02, 5.0), method="bounded")
        if res.fun < best[0]:
            best = (float(res.fun), float(res.x), d)
    sse, tau, d = best
    return tau, d * dt_s, math.sqrt(sse / len(response)) / scale


def channel_step(
    config: AircraftConfig, axis: int, step_mps2: float, seconds: float = LAG_STEP_S
) -> tuple[np.ndarray, np.ndarray]:
    """Closed inner loops (as flown) with an ENU acceleration step: the channel logs.

    Returns the initial channels ``(6,)`` at trim and ``(K, 6)`` after each control period:
    :meth:`~aircraft.adapter.JSBSimAircraft.loop_channels` (commanded and measured along-track
    specific force, load factor and bank).
    """
    ac = _trimmed(config)
    try:
        ac.engage_inner_loops(
            system_parameters(config, ac.trim_controls, CONTROL_DT_S, ac.gravity, ac.mass_kg)
        )
        steps = round(CONTROL_DT_S / FDM_DT_S)
        u = [0.0, 0.0, 0.0]
        u[axis] = step_mps2
        ac.read()
        a_t0 = _path_force(ac)[0]
        s = ac.state
        initial = np.array([0.0, a_t0, 1.0, s.load_factor, 0.0, s.phi_rad])
        log = []
        for _ in range(round(seconds / CONTROL_DT_S)):
            ac.command(*u)
            ac.run(steps)
            log.append(ac.loop_channels())
    finally:
        ac.close()
    return initial, np.array(log)


def measure_lags(config: AircraftConfig) -> dict[str, dict[str, float]]:
    """Channel lags of the closed inner loops: ``{channel: {tau_s, delay_s, rms}}``.

    Thrust from the along-track step (ENU east, flying east), load factor from the vertical
    step, bank from the lateral step; the fit window is the first ``LAG_FIT_S`` seconds.
    """
    out = {}
    k = round(LAG_FIT_S / CONTROL_DT_S)
    for name, axis, col in (("thrust", 0, 0), ("load", 2, 2), ("bank", 1, 4)):
        initial, log = channel_step(config, axis, step_size_mps2(config, axis))
        tau, delay, rms = fit_lag(log[:k, col], log[:k, col + 1], initial[col + 1], CONTROL_DT_S)
        out[name] = {"tau_s": tau, "delay_s": delay, "rms": rms}
    return out


def trimmed_gamma_limit(config: AircraftConfig, speed_mps: float, sign: int) -> dict[str, float]:
    """Steepest climb (``sign`` +1) or descent (-1) JSBSim's trim still solves at a speed.

    Steps the flight-path angle by ``GAMMA_SEARCH_STEP_RAD`` until the trim fails (the throttle
    it needs is out of range), then bisects between the last trim and the failure. Returns the
    trim point there (:func:`trim_point`). A cross-check of the sustained authority: it runs
    out of trim before the throttle reaches its stop when the thrust map is flat there.
    """
    good = trim_point(config, speed_mps, 0.0)
    good_gamma, bad_gamma = 0.0, None
    while bad_gamma is None and abs(good_gamma) < math.radians(30):
        g = good_gamma + sign * GAMMA_SEARCH_STEP_RAD
        try:
            good, good_gamma = trim_point(config, speed_mps, g), g
        except TrimFailureError:
            bad_gamma = g
    if bad_gamma is not None:
        for _ in range(GAMMA_SEARCH_BISECTIONS):
            g = 0.5 * (good_gamma + bad_gamma)
            try:
                good, good_gamma = trim_point(config, speed_mps, g), g
            except TrimFailureError:
                bad_gamma = g
    return good


def sustained_along_track(
    spec: PointMassSpec,
    speed_mps: float,
    throttle: float,
    gravity_mps2: float,
    drag_level_n: float | None = None,
    altitude_m: float | None = None,
) -> float:
    """``(T - D)/m`` at a throttle with the speed held, in the steady climb it sustains.

    Solves ``a = (T(throttle, V) - D(V, L = m g cos(gamma)))/m`` with ``sin(gamma) = a / g``
    by fixed-point iteration (the induced drag falls as the path steepens), ``g`` the vertical
    apparent gravity. ``T`` is the measured thrust map at ``altitude_m`` (the spec's altitude
    by default); ``D`` the polar with the ISA density, or, given ``drag_level_n`` (JSBSim's drag
    trimmed level at that speed), that drag less the polar's change of induced drag with the
    path.
    """
    from wingman.aircraft.pointmass import PointMassModel

    model = PointMassModel(spec)
    h = spec.altitude_m if altitude_m is None else altitude_m
    thrust = float(model.thrust_n(throttle, speed_mps, h))
    qs = float(model.half_rho_s(h)) * speed_mps**2
    weight = spec.mass_kg * gravity_mps2
    a = 0.0
    for _ in range(20):
        cos_gamma = math.sqrt(max(0.0, 1.0 - min(1.0, (a / gravity_mps2) ** 2)))
        drag = float(model.drag_n(speed_mps, weight * cos_gamma, h, weight))
        if drag_level_n is not None:
            drag = drag_level_n - spec.k_turn * weight**2 * (1 - cos_gamma**2) / qs
        a = (thrust - drag) / spec.mass_kg
    return a


def polar_speeds(stall_report: dict, top_mps: float) -> np.ndarray:
    """Level trims of the 1-g polar: ``N_POLAR_SPEEDS`` from just above the slowest to the top."""
    slowest = stall_report["slowest_level_trim"]["tas_mps"]
    return np.linspace(slowest + 0.2, top_mps - 0.2, N_POLAR_SPEEDS)


def map_speeds(config: AircraftConfig, slowest_tas_mps: float, top_mps: float) -> np.ndarray:
    """Thrust-map speeds: from the slowest level flight to past the top speed, and the trim's."""
    grid = np.linspace(slowest_tas_mps, MAP_TOP_SPEED_MARGIN * top_mps, N_MAP_SPEEDS)
    return np.unique(np.round(np.append(grid, config.trim.speed_mps), 3))


def identify_pointmass(
    config: AircraftConfig, stall_report: dict | None = None
) -> tuple[PointMassSpec, dict]:
    """Identify the Appendix A point mass of an airframe at its loading.

    See the module docstring for the procedure. The lags are measured on the inner loops the
    configuration flies (its ``[authority]`` and ``[gains]``); ``stall_report`` (of
    :func:`measure_stall`) gives the slowest level flight the thrust map starts at.

    Returns
    -------
    PointMassSpec
        The ``[pointmass]`` table.
    dict
        What was measured besides: the level and turning trims, the polar's residual, the
        band's lift-curve slope, whether ``CL`` at the protection alpha was measured or
        extrapolated, the lag fits, the engine lag, the top speed and the trimmed-climb
        cross-check.

    Raises
    ------
    TrimFailureError
        The aircraft cannot be trimmed level at one of the band's speeds.
    """
    if stall_report is None:
        stall_report = measure_stall(config)[1]
    speeds = band_speeds(config)
    throttles = np.linspace(0.0, 1.0, N_THROTTLES)
    level = [trim_point(config, float(v)) for v in speeds]
    turns, banks = [], []
    for b in TURN_BANKS_DEG:  # the level turns JSBSim can trim (power runs out at some bank)
        try:
            turns.append(trim_point(config, config.trim.speed_mps, bank_rad=math.radians(b)))
            banks.append(b)
        except TrimFailureError:
            break
    trim = trim_point(config, config.trim.speed_mps)
    top = top_speed_mps(config)
    polar = [trim_point(config, float(v), in_band=False) for v in polar_speeds(stall_report, top)]
    cd0, k = fit_polar(polar)
    k_turn = fit_turn_drag(trim, turns)
    cl = np.array([p["cl"] for p in level])
    alpha = np.array([p["alpha_rad"] for p in level])
    band_slope = float(np.polyfit(alpha, cl, 1)[0])
    cl_max, measured = protection_alpha_point(config, level)
    alpha_max = math.radians(config.limits.alpha_max_deg)
    cl_alpha = (cl_max - trim["cl"]) / (alpha_max - trim["alpha_rad"])
    grid = map_speeds(config, stall_report["slowest_level_trim"]["tas_mps"], top)
    altitudes = config.trim.altitude_m + np.asarray(MAP_ALTITUDE_OFFSETS_M)
    cl0 = trim["cl"] - cl_alpha * trim["alpha_rad"]
    alpha_stall = math.radians(stall_report["alpha_deg"])

    def level_alpha(v: float, h: float) -> float:
        cl_level = trim["weight_n"] / (
            0.5 * float(isa_density_kgpm3(h)) * v * v * trim["wing_area_m2"]
        )
        return min(max((cl_level - cl0) / cl_alpha, 0.0), alpha_stall)

    thrust = np.concatenate(
        [measure_thrust_map(config, grid, throttles, float(h), level_alpha) for h in altitudes]
    )
    lags = measure_lags(config)
    engine = engine_lag(config)
    spec = PointMassSpec(
        altitude_m=config.trim.altitude_m,
        mass_kg=round(trim["mass_kg"], 2),
        wing_area_m2=round(trim["wing_area_m2"], 4),
        drag_cl=tuple(round(p["cl"], 4) for p in sorted(polar, key=lambda p: p["cl"])),
        drag_cd=tuple(round(p["cd"], 5) for p in sorted(polar, key=lambda p: p["cl"])),
        cd0=round(cd0, 5),
        k_induced=round(k, 5),
        k_turn=round(k_turn, 5),
        cl0=round(cl0, 4),
        cl_alpha_per_rad=round(cl_alpha, 4),
        cl_alpha_max=round(cl_max, 4),
        thrust_altitudes_m=tuple(round(float(h), 1) for h in altitudes),
        thrust_speeds_mps=tuple(round(float(v), 3) for v in grid),
        thrust_throttles=tuple(round(float(t), 3) for t in throttles),
        thrust_n=tuple(tuple(round(float(x), 1) for x in row) for row in thrust),
        tau_engine_s=round(engine["tau_s"], 3),
        tau_thrust_s=round(lags["thrust"]["tau_s"], 3),
        tau_load_s=round(lags["load"]["tau_s"], 3),
        tau_bank_s=round(lags["bank"]["tau_s"], 3),
        delay_thrust_s=round(lags["thrust"]["delay_s"], 4),
        delay_load_s=round(lags["load"]["delay_s"], 4),
        delay_bank_s=round(lags["bank"]["delay_s"], 4),
        top_speed_mps=round(top, 2),
    )
    g, v0 = trim["gravity_mps2"], config.trim.speed_mps
    a_max = sustained_along_track(spec, v0, 1.0, g, trim["drag_n"])
    a_min = sustained_along_track(spec, v0, 0.0, g, trim["drag_n"])
    spec = dataclasses.replace(
        spec,
        sustained_along_track_max_mps2=round(a_max, 3),
        sustained_along_track_min_mps2=round(a_min, 3),
        climb_rate_max_mps=round(v0 * a_max / g, 3),
    )
    climb = trimmed_gamma_limit(config, v0, +1)
    descent = trimmed_gamma_limit(config, v0, -1)
    polar_error = [(cd0 + k * p["cl"] ** 2) / p["cd"] - 1.0 for p in polar]
    keys = ("airspeed_mps", "throttle", "alpha_rad", "cl", "cd", "drag_n")
    report = {
        "level_trims": [{key: p[key] for key in keys} for p in level],
        "turn_trims": [
            {"bank_deg": b, **{key: p[key] for key in keys}}
            for b, p in zip(banks, turns, strict=True)
        ],
        "polar_relative_error": polar_error,
        "lift_slope_band_per_rad": band_slope,
        "cl_alpha_max_measured": measured,
        "lags": lags,
        "engine_lag": engine,
        "top_speed_mps": top,
        "trimmed_climb": {
            "gamma_deg": math.degrees(climb["gamma_rad"]),
            "throttle": climb["throttle"],
            "along_track_mps2": g * math.sin(climb["gamma_rad"]),
            "climb_rate_mps": v0 * math.sin(climb["gamma_rad"]),
        },
        "trimmed_descent": {
            "gamma_deg": math.degrees(descent["gamma_rad"]),
            "throttle": descent["throttle"],
            "along_track_mps2": g * math.sin(descent["gamma_rad"]),
        },
    }
    return spec, report


def sustained_authority(config: AircraftConfig, spec: PointMassSpec) -> AuthoritySpec:
    """``[authority]`` with the sustained along-track values of an identified point mass."""
    return dataclasses.replace(
        config.authority,
        along_track_max_mps2=spec.sustained_along_track_max_mps2,
        along_track_min_mps2=spec.sustained_along_track_min_mps2,
    )


def identify(
    config: AircraftConfig, authority: Literal["step", "sustained"] = "sustained"
) -> tuple[AircraftConfig, dict]:
    """Run the whole procedure; returns the updated config and a report of what was measured.

    Parameters
    ----------
    config : AircraftConfig
        The aircraft as configured now (its inner loops fly the lag steps).
    authority : {"step", "sustained"}, optional
        Which along-track authority the returned configuration carries: the sustained values
        with the speed held (``sustained``, the default: trimmed climbs and descents at the
        trim speed) or the force 3 s into a throttle step with the elevator held (``step``,
        mid-transient and 13-19 % low; what the aircraft files held before). The report has
        both, and the current ones, either way.

    Returns
    -------
    AircraftConfig
        With the identified ``[authority]``, ``[gains]`` and ``[pointmass]``.
    dict
        ``sensitivities``, ``rise_time_s``, ``pointmass`` (:func:`identify_pointmass`'s report)
        and ``authority`` (``current``, ``step``, ``sustained`` along-track maxima and minima).
    """
    if authority not in ("step", "sustained"):
        raise ValueError(f"authority must be 'step' or 'sustained', not {authority!r}")
    stall, stall_report = measure_stall(config)
    pointmass, pm_report = identify_pointmass(config, stall_report)
    step_auth, sens = measure_authority(config)
    auth = step_auth
    if authority == "sustained":
        auth = sustained_authority(dataclasses.replace(config, authority=auth), pointmass)
    tau_e = pointmass.tau_engine_s
    updated = dataclasses.replace(config, authority=auth, gains=gains_from(sens, 0.0, tau_e))
    rises = {}
    for axis, name in enumerate(("east", "north", "up")):
        step = step_size_mps2(updated, axis)
        t, a = acceleration_step(updated, axis, step)
        rises[name] = rise_time_s(t, a, step)
    lag = round(max(rises.values()), 3)
    updated = dataclasses.replace(
        updated, gains=gains_from(sens, lag, tau_e), pointmass=pointmass, stall=stall
    )

    def along(a: AuthoritySpec) -> dict[str, float]:
        return {"max_mps2": a.along_track_max_mps2, "min_mps2": a.along_track_min_mps2}

    report = {
        "sensitivities": sens,
        "rise_time_s": rises,
        "stall": stall_report,
        "pointmass": pm_report,
        "authority": {
            "current": along(config.authority),
            "step": along(measure_authority(config)[0])
            if authority == "sustained"
            else along(auth),
            "sustained": {
                "max_mps2": pointmass.sustained_along_track_max_mps2,
                "min_mps2": pointmass.sustained_along_track_min_mps2,
                "climb_rate_max_mps": pointmass.climb_rate_max_mps,
            },
        },
    }
    return updated, report


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple | list):
        if value and isinstance(value[0], tuple | list):
            rows = ",\n".join(f"  {_toml_value(v)}" for v in value)
            return f"[\n{rows},\n]"
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)


def toml_table(name: str, spec) -> str:
    """Render a dataclass as a TOML table (tuples as arrays, nested tuples one row a line)."""
    body = "\n".join(
        f"{f.name} = {_toml_value(getattr(spec, f.name))}" for f in dataclasses.fields(spec)
    )
    return f"[{name}]\n{body}\n"


def _is_header(line: str) -> bool:
    text = line.strip()
    return (
        text.startswith("[")
        and not text.startswith("[[")
        and text.endswith("]")
        and ("=" not in text)
    )


def write_tables(path, config: AircraftConfig, tables: tuple[str, ...] = ("pointmass",)) -> None:
    """Replace (or append) tables of an aircraft TOML file; by default ``[pointmass]`` only.

    ``[authority]`` and ``[gains]`` feed the JSBSim inner loops and the stored regression
    baselines: pass them explicitly (or use :func:`write_all_tables`) to rewrite them.
    """
    path = Path(path)
    lines = path.read_text().splitlines(keepends=True)
    for name in tables:
        block = toml_table(name, getattr(config, name)) + "\n"
        start = next((i for i, ln in enumerate(lines) if ln.strip() == f"[{name}]"), None)
        if start is None:
            if lines and lines[-1].strip():
                lines.append("\n")
            lines.extend(block.rstrip("\n").splitlines(keepends=True))
            lines[-1] += "\n"
            continue
        end = next((i for i in range(start + 1, len(lines)) if _is_header(lines[i])), len(lines))
        if end == len(lines):
            block = block.rstrip("\n") + "\n"
        lines[start:end] = block.splitlines(keepends=True)
    path.write_text("".join(lines))


def write_all_tables(path, config: AircraftConfig) -> None:
    """Rewrite ``[authority]``, ``[gains]``, ``[stall]`` and ``[pointmass]``."""
    write_tables(path, config, ("authority", "gains", "stall", "pointmass"))
