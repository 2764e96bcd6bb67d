"""The Appendix A point-mass fixed-wing plant, identified from the JSBSim airframe.

One rung of the fidelity ladder between the double integrator and JSBSim: every UAV is a point
mass (Appendix A, Eq. A1-A4)

``m p'' = Xi_a [T - D, L sin(mu), L cos(mu)]^T + m g_app``,  ``p' = v``,

with the forces in the wind axes of the air-relative velocity ``v_a = v - w`` (``w`` the wind:
steady wind, gust and turbulence act on ``v_a`` as in JSBSim; the inertial velocity is
continuous), ``Xi_a`` the path matrix of Eq. A3 built from ``v_a``, ``mu = -phi`` the bank and
``g_app`` the apparent gravity of the rotating Earth that JSBSim integrates (Appendix A's
``-g e_z``: :mod:`aircraft.earth`). The forces come from the parameters
:func:`aircraft.identify.identify_pointmass` measures on the JSBSim model (``[pointmass]``,
:class:`aircraft.config.PointMassSpec`):

* thrust ``T`` along ``v_a``: the engine's steady thrust map of throttle, true airspeed and
  altitude (identified at three or more altitudes, up to the airframe's top speed; linear in
  between), reached with the engine's first-order lag ``tau_engine_s``;
* lift ``L = q S CL`` normal to ``v_a``, ``q = rho V_a^2 / 2`` with the ISA density at the
  aircraft's height (:mod:`aircraft.atmosphere`);
* drag ``D = q S (CD0 + k CL^2)``, the polar identified on level trims and level turns.

The command path is the JSBSim plant's (:mod:`aircraft.inner_loops`): the Appendix A inversion
of the acceleration command in true wind axes with the apparent gravity, then the same envelope
protection by priority (along-track specific force to ``[authority]`` and the soft speed band
in calibrated airspeed; bank to ``bank_max_deg``; load factor within alpha and structure, then
the speed band, then the air-path climb/dive band with speed priority), then the slow integral
on the lift-vector error. The channels:

* along track: the JSBSim system's throttle loop itself (feed-forward plus PI of ``[gains]`` on
  the along-track specific force ``(T - D)/m`` the point mass has, anti-windup at the stops),
  the thrust following the map at the commanded throttle with the engine lag;
* load factor: the lift coefficient lags toward ``n_c m G0 / (q S)`` with the closed loop's
  identified lag and dead time, so that the lift answers the dynamic pressure at once, and a
  change of the wind across the lift direction changes the angle of attack,
  ``dCL = CL_alpha (dw . e_L) / V_a``, before the loop takes it back (what a gust does to an
  aircraft that holds its attitude for an instant);
* bank toward ``phi_c``, with its identified lag and dead time.

Integration: the lags are solved exactly over each control period (their targets are held,
as JSBSim holds the controls); position and velocity by classical Runge-Kutta (RK4) on
``substeps`` equal steps per control period (default 1, at the control period: the dynamics
left to integrate are slow next to 60 Hz, and a test checks the default against 8 substeps).
The density, the thrust map's altitude and the steady wind are taken at each period's start.

Everything is batched: arrays over runs ``R`` and aircraft (leader first, then the ``N``
followers); no Python loop runs over runs or aircraft. Turbulence: JSBSim's two MIL-spec kinds,
MIL-F-8785C scales (:class:`DrydenTurbulence`).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from typing import TYPE_CHECKING

import numpy as np
from wingman.aircraft.atmosphere import RHO0_KGPM3, isa_density_kgpm3
from wingman.aircraft.config import AircraftConfig, PointMassSpec
from wingman.aircraft.earth import G0_MPS2, ApparentGravity
from wingman.aircraft.envelope import envelope_failure
from wingman.aircraft.gust import GustFront
from wingman.aircraft.inner_loops import (
    ALPHA_LIMITER_GAIN,
    PATH_PROTECTION_PER_RAD,
    SPEED_PITCH_PROTECTION_PER_MPS,
    SPEED_PROTECTION_PER_S,
)
from wingman.aircraft.plant import ORIGIN_LAT_RAD, ORIGIN_LON_RAD, GustSetup, TurbulenceSetup
from wingman.aircraft.wind import SteadyWind

DEFAULT_SUBSTEPS = 1
LOG_FIELDS = (
    "u_mps2", "achieved_mps2", "clipped", "clip_mps2", "bank_rad", "alpha_rad", "load_factor",
    "throttle", "airspeed_mps", "cas_mps", "a_t_c_mps2", "n_c", "phi_c_rad", "pitch_rad",
    "wind_steady_mps", "wind_gust_mps", "wind_turbulence_mps",
)  # fmt: skip

VECTOR_FIELDS = (
    "u_mps2",
    "achieved_mps2",
    "wind_steady_mps",
    "wind_gust_mps",
    "wind_turbulence_mps",
)

if TYPE_CHECKING:
    from wingman.controllers.model import LeaderReference


class PointMassModel:
    """The identified airframe of a :class:`~aircraft.config.PointMassSpec`, vectorised.

    Parameters
    ----------
    spec : PointMassSpec
        Identified parameters (``spec.identified`` must hold).

    Raises
    ------
    ValueError
        The spec holds no identification (``wingman identify NAME --write`` fills it).
    """

    GRID_SPEEDS = 271  # uniform airspeed grid the map is resampled on (for direct indexing)
    GRID_ALTITUDES = 9  # uniform altitude grid, likewise

    def __init__(self, spec: PointMassSpec) -> None:
        if not spec.identified:
            raise ValueError(
                "the [pointmass] table holds no identification: run `wingman identify NAME --write`"
            )
        self.spec = spec
        self.mass_kg = spec.mass_kg
        self.wing_area_m2 = spec.wing_area_m2
        self.altitudes = np.asarray(spec.thrust_altitudes_m, float)
        self.speeds = np.asarray(spec.thrust_speeds_mps, float)
        self.throttles = np.asarray(spec.thrust_throttles, float)
        table = spec.thrust_table_n()
        # The identified map, piecewise linear in altitude, airspeed and throttle, resampled on
        # uniform grids so that a lookup is arithmetic and eight gathers.
        self._h0, self._h1 = float(self.altitudes[0]), float(self.altitudes[-1])
        self._nh = self.GRID_ALTITUDES if len(self.altitudes) > 1 else 1
        grid_h = np.linspace(self._h0, self._h1, self._nh)
        self._dh = grid_h[1] - grid_h[0] if self._nh > 1 else 1.0
        self._v0, self._v1 = float(self.speeds[0]), float(self.speeds[-1])
        grid_v = np.linspace(self._v0, self._v1, self.GRID_SPEEDS)
        self._dv = grid_v[1] - grid_v[0]
        grid_t = np.linspace(0.0, 1.0, 2 * (len(self.throttles) - 1) + 1)
        self._dt, self._nt = grid_t[1] - grid_t[0], len(grid_t)

        def along(x, xp, fp, axis):
            return np.apply_along_axis(lambda f: np.interp(x, xp, f), axis, fp)

        uniform = along(grid_h, self.altitudes, table, 0) if self._nh > 1 else table
        uniform = along(grid_t, self.throttles, along(grid_v, self.speeds, uniform, 1), 2)
        self._flat = uniform.ravel()
        self.table = table

    def _cells(self, airspeed_mps, altitude_m):
        """Indices and weights on the uniform altitude and airspeed grids (held outside)."""
        x = (np.minimum(np.maximum(airspeed_mps, self._v0), self._v1) - self._v0) / self._dv
        i = np.minimum(x.astype(np.intp), self.GRID_SPEEDS - 2)
        if self._nh == 1:
            return i, x - i, np.zeros_like(i), np.zeros_like(x)
        z = (np.minimum(np.maximum(altitude_m, self._h0), self._h1) - self._h0) / self._dh
        k = np.minimum(z.astype(np.intp), self._nh - 2)
        return i, x - i, k, z - k

    def lookup(self, throttle, airspeed_mps, altitude_m) -> tuple[np.ndarray, np.ndarray]:
        """Steady thrust along the wind axis (N) and its slope in airspeed (N s/m), trilinear.

        Outside the identified speeds and altitudes the map is held (slope 0 outside the
        speeds); throttle clipped to 0..1.
        """
        throttle, airspeed_mps, altitude_m = np.broadcast_arrays(
            np.asarray(throttle, float), np.asarray(airspeed_mps, float), altitude_m
        )
        i, w, k, wh = self._cells(airspeed_mps, altitude_m)
        y = np.minimum(np.maximum(throttle, 0.0), 1.0) / self._dt
        j = np.minimum(y.astype(np.intp), self._nt - 2)
        f = y - j
        nt, nv, flat = self._nt, self.GRID_SPEEDS, self._flat

        def at(kk):
            base = (kk * nv + i) * nt + j
            t00, t01 = flat.take(base), flat.take(base + 1)
            t10, t11 = flat.take(base + nt), flat.take(base + nt + 1)
            lo = t00 + f * (t01 - t00)
            hi = t10 + f * (t11 - t10)
            return lo + w * (hi - lo), (hi - lo) / self._dv

        value, slope = at(k)
        if self._nh > 1:
            value1, slope1 = at(k + 1)
            value, slope = value + wh * (value1 - value), slope + wh * (slope1 - slope)
        inside = (airspeed_mps > self._v0) & (airspeed_mps < self._v1)
        return value, np.where(inside, slope, 0.0)

    def thrust_n(self, throttle, airspeed_mps, altitude_m=None) -> np.ndarray:
        """Steady thrust along the wind axis (N) at a throttle, airspeed and altitude."""
        h = self.spec.altitude_m if altitude_m is None else altitude_m
        return self.lookup(throttle, airspeed_mps, h)[0]

    def throttle_for(self, thrust_n, airspeed_mps, altitude_m) -> np.ndarray:
        """The least throttle whose steady thrust reaches ``thrust_n`` (1 if none), bisected.

        Below some throttle JSBSim's windmilling propeller gives less thrust at a higher
        throttle than at idle: the search runs on the map made monotone from its minimum.
        """
        thrust_n, airspeed_mps, altitude_m = np.broadcast_arrays(
            np.asarray(thrust_n, float), np.asarray(airspeed_mps, float), altitude_m
        )
        lo, hi = np.zeros(thrust_n.shape), np.ones(thrust_n.shape)
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            low = self.lookup(mid, airspeed_mps, altitude_m)[0] < thrust_n
            lo, hi = np.where(low, mid, lo), np.where(low, hi, mid)
        return hi

    def half_rho_s(self, altitude_m) -> np.ndarray:
        """``rho S / 2`` (kg/m) at altitudes (the ISA)."""
        return 0.5 * isa_density_kgpm3(altitude_m) * self.wing_area_m2

    def drag_n(self, airspeed_mps, lift_n, altitude_m=None, weight_n=None) -> np.ndarray:
        """Drag ``q S CD_1g(CL_W) + k_turn (L^2 - W^2) / (q S)`` (N), ``CL_W = W / (q S)``.

        The 1-g polar (:meth:`~aircraft.config.PointMassSpec.cd_1g`) at the weight ``W`` (the
        lift when not given) and the turns' induced drag of the lift beyond it.
        """
        h = self.spec.altitude_m if altitude_m is None else altitude_m
        qs = self.half_rho_s(h) * np.asarray(airspeed_mps, float) ** 2
        lift = np.asarray(lift_n, float)
        w = lift if weight_n is None else np.asarray(weight_n, float)
        return qs * self.spec.cd_1g(w / qs) + self.spec.k_turn * (lift * lift - w * w) / qs

    def alpha_rad(self, airspeed_mps, load_factor, altitude_m=None) -> np.ndarray:
        """Angle of attack of the lift curve ``CL = cl0 + cl_alpha alpha`` at a load factor."""
        h = self.spec.altitude_m if altitude_m is None else altitude_m
        cl = load_factor * self.mass_kg * G0_MPS2 / (self.half_rho_s(h) * airspeed_mps**2)
        return (cl - self.spec.cl0) / self.spec.cl_alpha_per_rad


def steady_climb_rad(
    model: PointMassModel,
    airspeed_mps: float,
    thrust_n: float,
    altitude_m: float | None = None,
    g_mps2: float = G0_MPS2,
) -> float:
    """Flight-path angle the point mass holds at an airspeed and thrust (Eq. A1, calm air).

    Steady straight flight of Appendix A: ``T - D(V, L) = m g sin(gamma)`` with
    ``L = m g cos(gamma)`` (no bank), by fixed-point iteration on ``gamma``; ``g`` the vertical
    apparent gravity.
    """
    w = model.mass_kg * g_mps2
    gamma = 0.0
    for _ in range(50):
        drag = float(model.drag_n(np.float64(airspeed_mps), w * math.cos(gamma), altitude_m, w))
        gamma = math.asin(max(-1.0, min(1.0, (thrust_n - drag) / w)))
    return gamma


def level_throttle(
    model: PointMassModel, airspeed_mps, altitude_m: float, g_mps2: float, bank_rad: float = 0.0
):
    """The throttle that holds level (turning) flight at airspeeds (1 where none does)."""
    v = np.asarray(airspeed_mps, float)
    weight = model.mass_kg * g_mps2
    drag = model.drag_n(v, weight / math.cos(bank_rad), altitude_m, weight)
    return model.throttle_for(drag, v, altitude_m)


def _clip(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``inner_loops._clip`` elementwise: ``lo`` below ``lo``, else ``hi`` above ``hi``."""
    return np.where(x < lo, lo, np.where(x > hi, hi, x))


def _nested(lo, hi, outer_lo, outer_hi):
    """:func:`aircraft.inner_loops.nested_band` elementwise."""
    lo = np.maximum(outer_lo, np.minimum(outer_hi, lo))
    return lo, np.maximum(lo, np.minimum(outer_hi, hi))


def _path_axes(vx, vy, vz):
    """``cos g, sin g, cos c, sin c`` of Xi (Eq. A3) for velocity components, and the speed.

    Given the air-relative velocity ``v_a = v - w`` it is the wind-axes frame ``Xi_a`` of
    :func:`aircraft.inversion.path_matrix` (what every caller here passes).

    A velocity without a horizontal part takes ``cos c = sin c = 0`` (fixed wings never fly
    one; the envelope fails them first).
    """
    h2 = vx * vx + vy * vy
    horizontal = np.sqrt(h2)
    speed = np.sqrt(h2 + vz * vz)
    inv_h = 1.0 / np.maximum(horizontal, 1e-12)
    inv_s = 1.0 / speed
    return horizontal * inv_s, vz * inv_s, vx * inv_h, vy * inv_h, speed


def invert_batched(
    u_enu_mps2: np.ndarray, v_air_enu_mps: np.ndarray, gravity_enu_mps2=(0.0, 0.0, -G0_MPS2)
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`aircraft.inversion.invert` over arrays ``(..., 3)``: ``(a_t, n, phi)`` (Eq. A3).

    ``u_enu_mps2`` is the acceleration command, ``v_air_enu_mps`` the air-relative velocity
    ``v - w`` whose wind axes carry the forces, ``gravity_enu_mps2`` the apparent gravity
    (``(..., 3)`` or ``(3,)``).
    """
    g = np.moveaxis(np.broadcast_to(np.asarray(gravity_enu_mps2, float), u_enu_mps2.shape), -1, 0)
    return _invert(np.moveaxis(u_enu_mps2, -1, 0), np.moveaxis(v_air_enu_mps, -1, 0), g)


def _invert(u, v, g):
    """Eq. A3 inverted on component-first arrays ``(3, ...)``; ``g`` the apparent gravity."""
    cg, sg, cc, sc, _ = _path_axes(v[0], v[1], v[2])
    wx, wy, wz = u[0] - g[0], u[1] - g[1], u[2] - g[2]
    horizontal = cc * wx + sc * wy
    a_t = cg * horizontal + sg * wz
    a_l = cc * wy - sc * wx
    a_n = cg * wz - sg * horizontal
    return a_t, np.sqrt(a_l * a_l + a_n * a_n) / G0_MPS2, np.arctan2(-a_l, a_n)


def forward_batched(
    a_t_mps2: np.ndarray,
    load_factor: np.ndarray,
    bank_rad: np.ndarray,
    v_air_enu_mps: np.ndarray,
    gravity_enu_mps2=(0.0, 0.0, -G0_MPS2),
) -> np.ndarray:
    """:func:`aircraft.inversion.forward` over arrays: acceleration ``(..., 3)``.

    The forces in the wind axes of the air-relative velocity ``v_air_enu_mps`` (Eq. A3), plus
    the apparent gravity.
    """
    v = np.moveaxis(v_air_enu_mps, -1, 0)
    cg, sg, cc, sc, _ = _path_axes(v[0], v[1], v[2])
    lift = load_factor * G0_MPS2
    w1, w2, w3 = a_t_mps2, -lift * np.sin(bank_rad), lift * np.cos(bank_rad)
    horizontal = cg * w1 - sg * w3
    out = np.stack([cc * horizontal - sc * w2, sc * horizontal + cc * w2, sg * w1 + cg * w3], -1)
    return out + np.asarray(gravity_enu_mps2, float)


class DrydenTurbulence:
    """Seeded turbulence velocities on every aircraft, JSBSim's two MIL-spec kinds (m/s, ENU).

    Scales and intensities are MIL-F-8785C's (Sec. 3.7.2.1-3.7.2.3, Figs. 7, 10, 11; the same
    in MIL-HDBK-1797 App. B and in JSBSim's ``FGWinds::Turbulence``, whose reading this
    follows), with ``h`` the altitude in ft (clipped at 10 ft): below 1000 ft
    ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2``, ``sigma_w = 0.1 W_20``,
    ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4`` (``W_20`` the wind at 20 ft);
    above 2000 ft ``L_u = L_v = L_w = 1750 ft`` and ``sigma`` from the probability-of-
    exceedance curve of MIL-F-8785C Fig. 7 at the severity index (JSBSim's
    ``turbulence/milspec/severity``, 1 "light" ... 7, probability of exceedance 2e-1 ... 1e-6;
    0 is none); linear in between. The filters, on unit white noise:

    * ``tustin``: the Dryden forms of MIL-F-8785C, ``H_u(s) = sigma_u sqrt(2 L_u / (pi V)) /
      (1 + (L_u / V) s)`` and ``H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) (L_v / V) s) /
      (1 + (L_v / V) s)^2`` (``H_w`` alike with ``L_w, sigma_w``), discretised by Tustin's
      method as JSBSim's ``tustin`` kind (Yeager 1998, NASA CR-206937, Eq. 18-20);
    * ``milspec``: the first-order forms of MIL-STD-1797A that JSBSim's ``milspec`` kind steps
      (Yeager 1998, Eq. 30-32): time constants ``L_u / V``, ``L_u / (2 V)``, ``L_w / (2 V)``,
      discretised exactly (zero-order hold).

    Filters from :func:`scipy.signal.cont2discrete`, each scaled so that its discrete output
    has exactly the variance ``sigma^2`` (:func:`scipy.linalg.solve_discrete_lyapunov`), at
    the leader's airspeed. ``u`` blows along each aircraft's heading, ``v`` to its right and
    ``w`` down, as the installed JSBSim orients them (measured: its ``u`` statistics follow the
    aircraft's heading; here the initial heading, held). The noise is one
    ``numpy.random.Generator(SeedSequence(seed))`` drawing ``(3, R, M)`` normals per step:
    same seed, same turbulence; each aircraft of each run its own realisation. JSBSim's
    generator and discretisation differ: the statistics match, the samples do not.

    Parameters
    ----------
    setup : TurbulenceSetup
        Kind, severity index, 20 ft wind.
    altitude_m : float
        Altitude of the scales (the trim altitude; JSBSim takes the current one).
    airspeed_mps : float
        Airspeed of the time constants.
    heading_rad : numpy.ndarray
        ``(R, M)`` heading of each aircraft, from east counter-clockwise (ENU track angle).
    step_s : float
        Discretisation step (the integration substep).
    seed : int
        Root seed.
    """

    # MIL-F-8785C Fig. 7 (as tabulated in JSBSim's FGWinds): sigma (ft/s) against altitude (ft)
    # for severity indices 1..7.
    POE_ALTITUDE_FT = (500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0,
                       55000.0, 65000.0, 75000.0, 80000.0)  # fmt: skip
    POE_SIGMA_FPS = (
        (3.2, 2.2, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        (4.2, 3.6, 3.3, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),
        (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),
        (11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1),
        (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
        (18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2),
    )
    KINDS = ("milspec", "tustin")

    def __init__(
        self,
        setup: TurbulenceSetup,
        altitude_m: float,
        airspeed_mps: float,
        heading_rad: np.ndarray,
        step_s: float,
        seed: int,
    ) -> None:
        from scipy.linalg import solve_discrete_lyapunov
        from scipy.signal import cont2discrete, tf2ss

        if setup.kind not in self.KINDS:
            raise ValueError(f"turbulence kind must be one of {self.KINDS}, not {setup.kind!r}")
        if not 0 <= setup.severity <= 7:
            raise ValueError(f"turbulence severity must be 0..7, got {setup.severity}")
        ft = 1.0 / 0.3048
        l_u, l_w, s_u, s_w = self.scales_ft(
            altitude_m * ft, setup.wind_20ft_mps * ft, setup.severity
        )
        self.sigma_mps = (s_u / ft, s_u / ft, s_w / ft)
        self.length_m = (l_u / ft, l_u / ft, l_w / ft)
        self._systems = []
        for i, (sigma, length) in enumerate(zip(self.sigma_mps, self.length_m, strict=True)):
            t = length / airspeed_mps
            if setup.kind == "milspec":  # first order, time constant t (u) or t / 2 (v, w)
                tc = t if i == 0 else t / 2
                num, den, method = [1.0], [tc, 1.0], "zoh"
            elif i == 0:  # Dryden H_u, unscaled
                num, den, method = [1.0], [t, 1.0], "bilinear"
            else:  # Dryden H_v, H_w, unscaled
                num, den, method = [math.sqrt(3) * t, 1.0], [t * t, 2 * t, 1.0], "bilinear"
            a, b, c, d, _ = cont2discrete(tf2ss(num, den), step_s, method=method)
            a, b, c, d = (np.atleast_2d(np.asarray(x, float)) for x in (a, b, c, d))
            # Output variance for unit-variance input: c P c^T + d^2, P = a P a^T + b b^T.
            p = solve_discrete_lyapunov(a, b @ b.T)
            var = float((c @ p @ c.T + d @ d.T)[0, 0])
            scale = sigma / math.sqrt(var) if var > 0 else 0.0
            self._systems.append((a, b[:, 0] * scale, c[0], float(d[0, 0]) * scale))
        heading_rad = np.asarray(heading_rad, float)
        shape = heading_rad.shape
        self._cos, self._sin = np.cos(heading_rad), np.sin(heading_rad)
        self._rng = np.random.default_rng(np.random.SeedSequence(seed))
        self._states = [np.zeros((a.shape[0], *shape)) for a, _, _, _ in self._systems]
        self._shape = shape

    @classmethod
    def scales_ft(cls, h_ft: float, w20_fps: float, severity: int) -> tuple[float, ...]:
        """``(L_u, L_w, sigma_u, sigma_w)`` (ft, ft/s) of MIL-F-8785C at an altitude."""
        h_ft = max(10.0, h_ft)
        if severity == 0:
            return max(h_ft, 1.0), max(h_ft, 1.0), 0.0, 0.0
        if h_ft <= 1000.0:
            f = 0.177 + 0.000823 * h_ft
            s_w = 0.1 * w20_fps
            return h_ft / f**1.2, h_ft, s_w / f**0.4, s_w
        high = float(np.interp(h_ft, cls.POE_ALTITUDE_FT, cls.POE_SIGMA_FPS[severity - 1]))
        if h_ft <= 2000.0:
            length = 1000.0 + (h_ft - 1000.0) / 1000.0 * 750.0
            s = 0.1 * w20_fps + (h_ft - 1000.0) / 1000.0 * (high - 0.1 * w20_fps)
            return length, length, s, s
        return 1750.0, 1750.0, high, high

    def step(self) -> np.ndarray:
        """Advance every filter one step: turbulence velocity ``(3, R, M)`` (ENU, m/s)."""
        noise = self._rng.standard_normal((3, *self._shape))
        out = []
        for i, (a, b, c, d) in enumerate(self._systems):
            x, e = self._states[i], noise[i]
            out.append(np.tensordot(c, x, 1) + d * e)
            self._states[i] = np.tensordot(a, x, 1) + b[:, None, None] * e
        along, right, down = out
        c, s = self._cos, self._sin
        return np.stack([along * c + right * s, along * s - right * c, -down])


class PointMassPlant:
    """Leader + followers as Appendix A point masses of one airframe, batched over runs.

    The interface of :class:`validation.loop.plants.Plant` (``measure``/``advance``) and of
    :class:`aircraft.plant.JSBSimPlant` (``failures``, ``extras``, ``close``). The leader flies
    its own autopilot (:func:`aircraft.inner_loops.leader_command`) toward its constant-velocity
    reference ``x_0(t) = x_0 + t [v_0; 0]``, the followers the commands of the loop.

    Channel states: the throttle command of the JSBSim system's throttle loop and the thrust,
    which lags the map at that throttle with the engine's time constant and answers the
    airspeed at once; the lift coefficient (lift ``q S CL`` answers the dynamic pressure at
    once, and a change of the wind across the lift direction changes the angle of attack at
    once, ``dCL = CL_alpha (dw . e_L) / V_a``, before the loop reacts; the loop then brings the
    load factor to its command with the identified lag) and the bank.

    Parameters
    ----------
    config : AircraftConfig
        The airframe (its ``[pointmass]``, ``[limits]``, ``[stall]``, ``[authority]``,
        ``[gains]`` and ``[leader]``).
    leader_x0 : numpy.ndarray
        ``(6,)`` leader initial state (ENU position m, velocity m/s).
    followers_x : numpy.ndarray
        ``(N, 6)`` follower initial states, the same in every run, or ``(R, N, 6)``.
    dt_s : float
        Control period (the command is held over it).
    n_runs : int, optional
        Batch size ``R`` (ignored when ``followers_x`` is ``(R, N, 6)``).
    gust : GustSetup, optional
        JSBSim's 1-cosine gust (local frame): on each gusted aircraft (the followers, and the
        leader if ``on_leader``) the wind ``vector (1 - cos(2 pi s / T)) / 2`` for
        ``0 <= s <= T``, ``s`` the time since the control step at which the gust reached it
        (:class:`aircraft.gust.GustFront`: all at ``start_s``, or a front moving at
        ``front_speed_mps``), as the JSBSim plant starts JSBSim's cosine gust.
    turbulence : TurbulenceSetup, optional
        MIL-spec turbulence (:class:`DrydenTurbulence`) on every aircraft; ``kind="none"`` is
        none.
    seed : int, optional
        Root seed of the turbulence noise.
    substeps : int, optional
        RK4 steps per control period (1: at the control period; the lags are exact anyway).
    log : bool, optional
        Keep the per-step logs of :meth:`extras` (off for large batches: they grow with
        ``K R (N + 1)``).
    reference : LeaderReference, optional
        A manoeuvring leader's reference, flown with its acceleration as feed-forward.
    wind : SteadyWind, optional
        Steady wind at each aircraft's ENU height ``z`` (the scenario's heights).
    mass_factor : float, optional
        The aircraft's mass over its identified one (the aerodynamics and thrust unchanged).
    gust_peaks_mps : numpy.ndarray, optional
        ``(R, 3)`` each run's peak gust vector (ENU, m/s; zero: none), in place of
        ``gust.vector_enu_mps`` (the points of a gust search flown as one batch); ``gust``
        still gives the start, duration, front speed and whether the leader is hit.

    Notes
    -----
    ENU ``z = 0`` lies so that the leader starts at the trim altitude, as in the JSBSim plant
    (over terrain at sea level): the altitude is ``z + trim altitude - leader z0``. A run that
    leaves the envelope (:func:`aircraft.envelope.envelope_failure`: ground, stall by alpha or
    by calibrated airspeed at the load factor, overspeed, load factor, bank, non-finite state;
    the limits and reasons of the JSBSim plant) is recorded in :meth:`failures` and frozen at
    its last state inside the envelope; the other runs go on, and :meth:`advance` never raises
    for one run. Alpha is that of the identified lift curve at the lift coefficient, the
    calibrated airspeed the equivalent one of the ISA.
    """

    name = "pointmass"
    _STATE = (
        "p", "v", "throttle", "thrust", "cl", "bank", "_i_lat", "_i_up", "_i_thrust", "_w_applied",
    )  # fmt: skip

    def __init__(
        self,
        config: AircraftConfig,
        leader_x0: np.ndarray,
        followers_x: np.ndarray,
        dt_s: float,
        n_runs: int = 1,
        gust: GustSetup | None = None,
        turbulence: TurbulenceSetup | None = None,
        seed: int = 0,
        substeps: int = DEFAULT_SUBSTEPS,
        log: bool = True,
        reference: LeaderReference | None = None,
        wind: SteadyWind | None = None,
        mass_factor: float = 1.0,
        gust_peaks_mps: np.ndarray | None = None,
    ) -> None:
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        if dt_s <= 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        self.config = config
        self.model = m = PointMassModel(config.pointmass)
        spec = config.pointmass
        followers_x = np.asarray(followers_x, float)
        if followers_x.ndim == 2:
            followers_x = np.repeat(followers_x[None], n_runs, axis=0)
        leader_x0 = np.asarray(leader_x0, float)
        r = followers_x.shape[0]
        x = np.concatenate([np.repeat(leader_x0[None, None], r, axis=0), followers_x], axis=1)
        self._n_runs, self._m = r, x.shape[1]
        self._dt, self._h, self._substeps = dt_s, dt_s / substeps, substeps
        self._k = 0
        self._ref0 = leader_x0.copy()
        self._reference = reference
        self._h0 = config.trim.altitude_m - float(leader_x0[2])
        self._steady = wind if wind is not None and not wind.calm else None
        self.gravity = ApparentGravity.at_point(
            ORIGIN_LAT_RAD, ORIGIN_LON_RAD, config.trim.altitude_m
        )
        # State, component first: position and velocity (3, R, M); channels (R, M).
        self.p = np.ascontiguousarray(np.moveaxis(x[..., :3], -1, 0))
        self.v = np.ascontiguousarray(np.moveaxis(x[..., 3:], -1, 0))
        self._mass = m.mass_kg * mass_factor
        self._inv_mass = 1.0 / self._mass
        self._k_turn = spec.k_turn
        self._steady_now = self._steady_at(self.p)
        # Channels start in steady flight on each aircraft's air path (level: n = g/G0, T = D).
        altitude = self.p[2] + self._h0
        va = self.v - self._steady_now
        cg, sg, _, _, speed = _path_axes(*va)
        qs = m.half_rho_s(altitude) * speed * speed
        weight = self._mass * -self._g_app(self.v, altitude)[2]
        self._weight_n = self._mass * self.gravity.up_mps2  # the 1-g lift of the drag polar
        self.cl = cg * weight / qs
        self.bank = np.zeros((r, self._m))
        needed = qs * self._cd(self.cl, self._weight_n / qs) + weight * sg
        self.throttle = m.throttle_for(needed, speed, altitude)
        self.thrust = m.lookup(self.throttle, speed, altitude)[0]
        self._trim_throttle = self.throttle.copy()
        self._i_lat = np.zeros((r, self._m))
        self._i_up = np.zeros((r, self._m))
        self._i_thrust = np.zeros((r, self._m))
        self._w_applied = np.zeros((3, r, self._m))  # the wind the lift coefficient has seen
        self._taus = (spec.tau_engine_s, spec.tau_load_s, spec.tau_bank_s)
        # exp(-s / tau) at the RK4 stage offsets s = i h / 2 from the period's start, and at
        # 0, h/2, h within a substep (tau = 0: no lag).
        offsets = 0.5 * self._h * np.arange(2 * substeps + 1)

        def decay(s: np.ndarray, tau: float) -> np.ndarray:
            return np.exp(-s / tau) if tau > 0 else (s == 0).astype(float)

        self._decays = [decay(offsets, tau) for tau in self._taus]
        self._local_cl_decay = decay(offsets[:3], spec.tau_load_s)
        # beyond the protection alpha the alpha limiter's loop gain shortens the lag 1 + gain x
        self._limited_cl_decay = decay(offsets[:3], spec.tau_load_s / (1.0 + ALPHA_LIMITER_GAIN))
        self._delay_steps = [round(d / dt_s) for d in (spec.delay_load_s, spec.delay_bank_s)]
        initial = (cg * weight / (self._mass * G0_MPS2), self.bank)  # load factor, bank
        self._lines = [
            deque([init.copy()] * d, maxlen=max(1, d))
            for d, init in zip(self._delay_steps, initial, strict=True)
        ]
        self._gust = None
        peaks = None if gust_peaks_mps is None else np.asarray(gust_peaks_mps, float)
        if gust is not None and (any(gust.vector_enu_mps) if peaks is None else np.any(peaks)):
            gusted = np.ones((r, self._m), bool)
            gusted[:, 0] = gust.on_leader
            vec = np.asarray(gust.vector_enu_mps, float)
            if peaks is not None:  # one peak per run, for each of its aircraft (run-major)
                if peaks.shape != (r, 3):
                    raise ValueError(f"gust_peaks_mps {peaks.shape}, expected {(r, 3)}")
                vec = peaks.T[:, :, None]
            front = GustFront(
                vec if peaks is None else np.repeat(peaks, self._m, axis=0),
                gust.start_s,
                gust.front_speed_mps,
                leader_x0[:3] + gust.start_s * leader_x0[3:]
                if reference is None
                else reference.at(gust.start_s)[:3],
                gusted.ravel(),
            )
            self._gust = (front, vec.reshape(3, -1, 1), gust.duration_s, gusted)
        self._turb = None
        self._turb_now: np.ndarray | float = 0.0
        if turbulence is not None and turbulence.kind != "none":
            self._turb = DrydenTurbulence(
                turbulence,
                config.trim.altitude_m,
                float(np.linalg.norm(leader_x0[3:])),
                np.arctan2(va[1], va[0]),
                self._h,
                seed,
            )
            self._turb_now = self._turb.step()
        self._w_applied = self._wind(0.0) + np.zeros_like(self._w_applied)
        self._failed = np.zeros(r, bool)
        self._failures: list[dict | None] = [None] * r
        self._log_on = log
        self._log: list[tuple] = []
        self._alpha_max = math.radians(config.limits.alpha_max_deg)
        # The point mass's lift line (the normal force's coefficient, thrust included, as
        # identified) reaches the stall alpha at its own CL_max: its stall speed is that one's.
        st = config.stall
        cl_stall = spec.cl0 + spec.cl_alpha_per_rad * math.radians(st.alpha_deg)
        self._stall = (
            dataclasses.replace(
                st,
                cl_max=cl_stall,
                speed_1g_cas_mps=st.speed_1g_cas_mps * math.sqrt(st.cl_max / cl_stall),
            )
            if st.identified
            else st
        )
        self._check(np.ones(r, bool))

    # ------------------------------------------------------------------ interface
    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """Follower states ``(R, N, 6)`` and leader states ``(R, 6)`` (ENU, inertial)."""
        x = np.moveaxis(np.concatenate([self.p, self.v]), 0, -1)
        return x[:, 1:].copy(), x[:, 0].copy()

    def failures(self) -> list[dict | None]:
        """Per run, ``{reason, time_s, aircraft, detail}`` of its first failure, or None.

        The dict of :meth:`aircraft.envelope.EnvelopeExceeded.as_dict`; ``UAV0`` is the leader.
        """
        return list(self._failures)

    def load_factor(self) -> np.ndarray:
        """Achieved load factor ``q S CL / (m G0)`` now, ``(R, N+1)`` (leader first)."""
        va = self.v - self._wind(self._k * self._dt)
        hrs = self.model.half_rho_s(self.p[2] + self._h0)
        return hrs * np.einsum("i...,i...->...", va, va) * self.cl / (self._mass * G0_MPS2)

    def advance(self, u_mps2: np.ndarray) -> None:
        """Fly one control period: leader autopilot, followers' commands, protection, lags.

        Parameters
        ----------
        u_mps2 : numpy.ndarray
            ``(R, N, 3)`` commanded accelerations of the followers (ENU, m/s^2).
        """
        u_mps2 = np.asarray(u_mps2, float)
        if u_mps2.shape != (self._n_runs, self._m - 1, 3):
            raise ValueError(
                f"command shape {u_mps2.shape}, expected {(self._n_runs, self._m - 1, 3)}"
            )
        t = self._k * self._dt
        lead = self.config.leader
        if self._reference is None:
            ref, v_ref, a_ref = self._ref0[:3] + t * self._ref0[3:], self._ref0[3:], 0.0
        else:
            state = self._reference.state(self._k)
            ref, v_ref, a_ref = state[:3], state[3:], self._reference.accel(self._k)[:, None]
        u = np.empty((3, self._n_runs, self._m))
        u[:, :, 1:] = np.moveaxis(u_mps2, -1, 0)
        u[:, :, 0] = (
            -lead.position_gain * (self.p[:, :, 0] - ref[:, None])
            - (lead.velocity_gain * (self.v[:, :, 0] - v_ref[:, None]))
            + a_ref
        )
        before = [getattr(self, name) for name in self._STATE]  # updates make new arrays
        if self._gust is not None:
            front, _, _, gusted = self._gust
            if np.isnan(front.start_s[gusted.ravel()]).any():
                front.update(t, np.moveaxis(self.p, 0, -1).reshape(-1, 3))
        throttle_c, targets, report = self._protect(u, t)
        applied = []
        for line, steps, target in zip(self._lines, self._delay_steps, targets, strict=True):
            if steps == 0:
                applied.append(target)
            else:
                applied.append(line[0])
                line.append(target)
        self._integrate(t, throttle_c, *applied)
        self._k += 1
        self._steady_now = self._steady_at(self.p)
        self._check(~self._failed)
        if self._failed.any():
            frozen = self._failed
            for name, old in zip(self._STATE, before, strict=True):
                now = getattr(self, name)
                now[..., frozen, :] = old[..., frozen, :]
        if self._log_on:
            self._log.append((u, *report))

    def extras(self) -> dict[str, np.ndarray]:
        """Per-step logs like :meth:`aircraft.plant.JSBSimPlant.extras`, leader first.

        ``(K, N+1, ...)`` for one run, ``(K, R, N+1, ...)`` for a batch: commanded and achieved
        acceleration (achieved as the loops measure it when the command arrives, the JSBSim
        plant's convention), whether and by how much the envelope clipped the command, the
        clipped command, and bank, alpha, load factor, throttle, true and calibrated airspeed,
        pitch (air-path angle plus alpha) and the wind's three parts at the start of the
        period. Empty with ``log=False``.
        """
        if not self._log:
            return {}
        cols = list(zip(*self._log, strict=True))
        out = {name: np.stack(col) for name, col in zip(LOG_FIELDS, cols, strict=True)}
        for name in VECTOR_FIELDS:  # logged component first: (K, 3, R, M) -> (K, R, M, 3)
            out[name] = np.moveaxis(out[name], 1, -1)
        out["clipped"] = out["clipped"].astype(bool)
        if self._n_runs == 1:
            out = {k: v[:, 0] for k, v in out.items()}
        return out

    def close(self) -> None:
        """Nothing to release (the interface of the JSBSim plant)."""

    # ------------------------------------------------------------------ internals
    def _steady_at(self, p: np.ndarray) -> np.ndarray | float:
        """Steady wind ``(3, R, M)`` (or 0) at the positions' ENU heights."""
        if self._steady is None:
            return 0.0
        return np.moveaxis(self._steady.at(p[2]), -1, 0)

    def _cd(self, cl, cl_w):
        """Drag coefficient at ``CL`` with ``CL_W = W / (q S)`` (:meth:`PointMassModel.drag_n`)."""
        return self.model.spec.cd_1g(cl_w) + self._k_turn * (cl * cl - cl_w * cl_w)

    def _g_app(self, v: np.ndarray, altitude_m: np.ndarray) -> tuple:
        """Apparent gravity, three ``(R, M)`` arrays (:meth:`ApparentGravity.at`, batched).

        ``altitude_m`` may be the change of gravitation since the reference point instead
        (:meth:`_gravitation_change`), computed once per period.
        """
        gr = self.gravity
        ge, gn, gu = gr.static_enu_mps2
        _, on, ou = gr.omega_enu_rad_s
        dg = self._gravitation_change(altitude_m)
        return ge - 2.0 * (on * v[2] - ou * v[1]), gn - 2.0 * ou * v[0], gu - dg + 2.0 * on * v[0]

    def _gravitation_change(self, altitude_m: np.ndarray) -> np.ndarray:
        """``|G|(h) - |G|`` at the reference point (inverse-square law)."""
        gr = self.gravity
        return gr.gravitation_at(altitude_m - self.config.trim.altitude_m) - gr.gravitation_mps2

    def _wind(self, t: float) -> np.ndarray | float:
        """Wind ``(3, R, M)`` (or 0) at ``t``: steady wind, the 1-cosine gust, the turbulence."""
        w = self._turb_now + self._steady_now
        if self._gust is not None:
            w = w + self._gust_at(t)
        return w

    def _gust_at(self, t: float) -> np.ndarray | float:
        """The 1-cosine gust ``(3, R, M)`` (or 0) at ``t``."""
        front, vec, duration, _ = self._gust
        s = t - front.start_s.reshape(self._n_runs, self._m)  # NaN: not reached yet
        active = (s >= 0.0) & (s <= duration)
        if not active.any():
            return 0.0
        shape = 0.5 * (1.0 - np.cos((2 * math.pi / duration) * np.where(active, s, 0.0)))
        return np.where(active, shape, 0.0) * vec

    def _acceleration(
        self, v, wind, thrust, cl, sin_phi, cos_phi, hrs, dg, cd_w, clw2
    ) -> np.ndarray:
        """Eq. A1-A3 in the wind axes of ``v - wind``: acceleration ``(3, R, M)``.

        ``thrust = (T_0, dT/dV, V_0)``: the thrust at the airspeed ``V`` is
        ``T_0 + dT/dV (V - V_0)`` (the map linearised over the period); lift ``q S CL``, drag
        ``q S (CD_1g + k_turn (CL^2 - CL_W^2))`` with the 1-g polar ``cd_w`` and ``clw2 =
        CL_W^2`` of the period's start, ``hrs = rho S / 2``; plus the apparent gravity at ``v``
        (``dg`` the gravitation's change with height, :meth:`_gravitation_change`).
        """
        va = v - wind
        cg, sg, cc, sc, speed = _path_axes(va[0], va[1], va[2])
        t0, slope, v0 = thrust
        qs_m = hrs * self._inv_mass * speed * speed
        w1 = (t0 + slope * (speed - v0)) * self._inv_mass - qs_m * (
            cd_w + self._k_turn * (cl * cl - clw2)
        )
        lift_g = qs_m * cl
        w2, w3 = -lift_g * sin_phi, lift_g * cos_phi
        horizontal = cg * w1 - sg * w3
        ge, gn, gu = self.gravity.static_enu_mps2
        _, on, ou = self.gravity.omega_enu_rad_s
        out = np.empty_like(va)
        out[0] = cc * horizontal - sc * w2 + ge - 2.0 * (on * v[2] - ou * v[1])
        out[1] = sc * horizontal + cc * w2 + gn - 2.0 * ou * v[0]
        out[2] = sg * w1 + cg * w3 + gu - dg + 2.0 * on * v[0]
        return out

    def _protect(self, u: np.ndarray, t: float):
        """The command path of :meth:`aircraft.inner_loops.InnerLoops.step`, batched.

        Inversion (Eq. A3) in true wind axes with the apparent gravity, envelope protection by
        priority, lift-vector integral, and the throttle loop of the JSBSim system. Returns the
        throttle command, the channel targets ``(n_c, phi_c)`` and the log entries.
        """
        lim, auth, m = self.config.limits, self.config.authority, self.model
        gains = self.config.gains
        v = self.v
        wind = self._wind(t)
        va = v - wind
        airspeed = np.sqrt(va[0] * va[0] + va[1] * va[1] + va[2] * va[2])
        altitude = self.p[2] + self._h0
        rho = self._rho  # the ISA at this state (_check computed it)
        hrs = 0.5 * rho * m.wing_area_m2
        qs = hrs * airspeed * airspeed
        cas = airspeed * np.sqrt(rho / RHO0_KGPM3)
        load_factor = qs * self.cl / (self._mass * G0_MPS2)
        g_app = self._g_app(v, altitude)
        a_t, n, phi = _invert(u, va, g_app)
        cg, sg, cc, sc, _ = _path_axes(va[0], va[1], va[2])
        cl_w = self._weight_n / qs
        cd_w = m.spec.cd_1g(cl_w)  # the 1-g polar at this dynamic pressure, held over the period
        self._period = (airspeed, hrs, cd_w, cl_w * cl_w)
        lo = np.maximum(
            auth.along_track_min_mps2, SPEED_PROTECTION_PER_S * (lim.speed_min_cas_mps - cas)
        )
        hi = np.minimum(
            auth.along_track_max_mps2, SPEED_PROTECTION_PER_S * (lim.speed_max_cas_mps - cas)
        )
        a_t_c = _clip(a_t, lo, np.maximum(lo, hi))
        bank_max = math.radians(lim.bank_max_deg)
        phi_c = np.minimum(np.maximum(phi, -bank_max), bank_max)
        sin_pc, cos_pc = np.sin(phi_c), np.cos(phi_c)
        # Load band (InnerLoops._load_band): alpha and structure > speed > path angle.
        g_up = -g_app[2]
        gamma = np.arcsin(sg)
        v_dot_wanted = a_t - g_up * sg
        gamma_hi = np.minimum(
            math.radians(lim.climb_max_deg),
            np.arcsin(
                np.minimum(np.maximum((auth.along_track_max_mps2 - v_dot_wanted) / g_up, -1), 1)
            ),
        )
        gamma_lo = np.maximum(
            -math.radians(lim.dive_max_deg),
            np.arcsin(
                np.minimum(np.maximum((auth.along_track_min_mps2 - v_dot_wanted) / g_up, -1), 0)
            ),
        )
        n_level = (g_up / G0_MPS2) * cg / np.maximum(0.2, cos_pc)
        alpha = (self.cl - m.spec.cl0) / m.spec.cl_alpha_per_rad
        lift_per_rad = qs * m.spec.cl_alpha_per_rad / (self._mass * G0_MPS2)
        n_hi = np.minimum(
            lim.load_factor_max, load_factor + lift_per_rad * (self._alpha_max - alpha)
        )
        n_lo = np.minimum(lim.load_factor_min, n_hi)
        n_lo, n_hi = _nested(
            n_level + SPEED_PITCH_PROTECTION_PER_MPS * (cas - lim.speed_max_cas_mps),
            n_level - SPEED_PITCH_PROTECTION_PER_MPS * (lim.speed_min_cas_mps - cas),
            n_lo,
            n_hi,
        )
        n_lo, n_hi = _nested(
            n_level - PATH_PROTECTION_PER_RAD * (gamma - gamma_lo),
            n_level + PATH_PROTECTION_PER_RAD * (gamma_hi - gamma),
            n_lo,
            n_hi,
        )
        n_c = _clip(n, n_lo, n_hi)
        clipped = (a_t_c != a_t) | (n_c != n) | (phi_c != phi)
        lift_c = n_c * G0_MPS2
        a_l_c, a_n_c = -lift_c * sin_pc, lift_c * cos_pc
        # Specific force now, in the wind axes: what the JSBSim loops measure.
        drag = qs * (cd_w + self._k_turn * (self.cl * self.cl - cl_w * cl_w))
        a_t_meas = (self.thrust - drag) * self._inv_mass
        lift_now = qs * self.cl * self._inv_mass
        a_l_meas, a_n_meas = -lift_now * np.sin(self.bank), lift_now * np.cos(self.bank)
        # Slow integral on the lift vector (InnerLoops.step), only while nothing is clipped.
        free = ~clipped
        dt, lift_i = self._dt, gains.lift_i
        self._i_lat = np.where(free, self._i_lat + (a_l_c - a_l_meas) * dt, self._i_lat)
        self._i_up = np.where(free, self._i_up + (a_n_c - a_n_meas) * dt, self._i_up)
        a_l_cmd = a_l_c + lift_i * self._i_lat
        a_n_cmd = a_n_c + lift_i * self._i_up
        phi_cmd = np.minimum(np.maximum(np.arctan2(-a_l_cmd, a_n_cmd), -bank_max), bank_max)
        n_cmd = _clip(np.sqrt(a_l_cmd * a_l_cmd + a_n_cmd * a_n_cmd) / G0_MPS2, n_lo, n_hi)
        # The throttle loop of the JSBSim system: feed-forward + PI on the specific force.
        e_t = a_t_c - a_t_meas
        raw = (
            self._trim_throttle
            + gains.thrust_ff * a_t_c
            + gains.thrust_p * e_t
            + gains.thrust_i * self._i_thrust
        )
        self._i_thrust = np.where((raw > 0) & (raw < 1), self._i_thrust + e_t * dt, self._i_thrust)
        throttle_c = np.minimum(np.maximum(raw, 0.0), 1.0)
        report = ()
        if self._log_on:
            # |forward(clipped) - forward(raw)|: Xi is a rotation, so the path-frame difference.
            d1 = a_t_c - a_t
            d2 = -lift_c * sin_pc + n * G0_MPS2 * np.sin(phi)
            d3 = lift_c * cos_pc - n * G0_MPS2 * np.cos(phi)
            clip_mps2 = np.where(clipped, np.sqrt(d1 * d1 + d2 * d2 + d3 * d3), 0.0)
            horizontal = cg * a_t_meas - sg * a_n_meas
            achieved = np.stack(
                [
                    cc * horizontal - sc * a_l_meas + g_app[0],
                    sc * horizontal + cc * a_l_meas + g_app[1],
                    sg * a_t_meas + cg * a_n_meas + g_app[2],
                ]
            )
            steady = self._steady_now + np.zeros_like(va)
            gust = (self._gust_at(t) if self._gust is not None else 0.0) + np.zeros_like(va)
            turb = self._turb_now + np.zeros_like(va)
            report = (
                achieved,
                clipped,
                clip_mps2,
                self.bank,
                alpha,
                load_factor,
                self.throttle,
                airspeed,
                cas,
                a_t_c,
                n_c,
                phi_c,
                gamma + alpha,
                steady,
                gust,
                turb,
            )
        return throttle_c, (n_cmd, phi_cmd), report

    def _integrate(self, t0: float, throttle_c, n_c, phi_c) -> None:
        """Exact lags and RK4 translation over the control period, the targets held.

        The lags are solved in closed form from the period's start: the thrust toward the map
        at the commanded throttle (engine lag), the lift coefficient and the bank. The map is
        linearised in airspeed over the period about its start. At each substep's start the
        lift coefficient takes the change of the wind across the lift direction,
        ``dCL = CL_alpha (dw . e_L) / V_a``, which then decays with the load-factor lag.
        """
        h, m = self._h, self.model
        d_t, _, d_b = self._decays
        cap = m.spec.cl0 + m.spec.cl_alpha_per_rad * self._alpha_max
        limited = self.cl > cap
        local = [
            np.where(limited, f, s)
            for f, s in zip(self._limited_cl_decay, self._local_cl_decay, strict=True)
        ]
        cl_alpha = m.spec.cl_alpha_per_rad
        p, v = self.p, self.v
        thrust0, bank0 = self.thrust, self.bank
        altitude = p[2] + self._h0
        speed0, hrs, cd_w, clw2 = self._period  # from _protect, the same state
        dg = self._gravitation_change(altitude)
        t_c, s_c = m.lookup(throttle_c, speed0, altitude)
        cl_c = n_c * self._mass * G0_MPS2 / (hrs * speed0 * speed0)
        # The alpha limiter acts on the measured alpha, not through the load loop's dead time:
        # the lift coefficient's target never passes the one of the protection alpha.
        cl_c = np.minimum(cl_c, cap)
        excess = self.cl - cl_c
        gusty = self._gust is not None or self._turb is not None
        for j in range(self._substeps):
            s0 = t0 + j * h
            if j and self._turb is not None:
                self._turb_now = self._turb.step()
            wind0 = self._wind(s0)
            if gusty:
                va = v - wind0
                cg, sg, cc, sc, speed = _path_axes(va[0], va[1], va[2])
                bank = phi_c + (bank0 - phi_c) * d_b[2 * j]
                dw = wind0 - self._w_applied
                across = -np.sin(bank) * (cc * dw[1] - sc * dw[0]) + np.cos(bank) * (
                    cg * dw[2] - sg * (cc * dw[0] + sc * dw[1])
                )
                excess = excess + cl_alpha * across / speed
                self._w_applied = wind0 + np.zeros_like(self._w_applied)
            stages = []
            for k in range(3):
                i = 2 * j + k
                phi = phi_c + (bank0 - phi_c) * d_b[i]
                stages.append(
                    (
                        (t_c + (thrust0 - t_c) * d_t[i], s_c, speed0),
                        cl_c + excess * local[k],
                        np.sin(phi),
                        np.cos(phi),
                        hrs,
                        dg,
                        cd_w,
                        clw2,
                    )
                )
            w_mid, w_end = self._wind(s0 + 0.5 * h), self._wind(s0 + h)
            k1 = self._acceleration(v, wind0, *stages[0])
            v2 = v + 0.5 * h * k1
            k2 = self._acceleration(v2, w_mid, *stages[1])
            v3 = v + 0.5 * h * k2
            k3 = self._acceleration(v3, w_mid, *stages[1])
            v4 = v + h * k3
            k4 = self._acceleration(v4, w_end, *stages[2])
            p = p + (h / 6.0) * (v + 2.0 * (v2 + v3) + v4)
            v = v + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
            excess = excess * local[2]
        if self._turb is not None:  # the sample of the next period's start
            self._turb_now = self._turb.step()
        va1 = v - self._wind(t0 + self._dt)
        speed1 = np.sqrt(va1[0] * va1[0] + va1[1] * va1[1] + va1[2] * va1[2])
        self.p, self.v = p, v
        self.throttle = throttle_c
        self.thrust = t_c + (thrust0 - t_c) * d_t[-1] + s_c * (speed1 - speed0)
        self.cl = cl_c + excess
        self.bank = phi_c + (bank0 - phi_c) * d_b[-1]

    def _check(self, alive: np.ndarray) -> None:
        """Record the first envelope failure of each live run (the JSBSim plant's limits)."""
        lim, stall = self.config.limits, self._stall
        t = self._k * self._dt
        va = self.v - self._wind(t)
        v2 = va[0] * va[0] + va[1] * va[1] + va[2] * va[2]
        altitude = self.p[2] + self._h0
        self._rho = rho = isa_density_kgpm3(altitude)
        cas = np.sqrt(v2 * rho / RHO0_KGPM3)
        alpha = (self.cl - self.model.spec.cl0) / self.model.spec.cl_alpha_per_rad
        agl = altitude
        n = 0.5 * rho * self.model.wing_area_m2 * v2 * self.cl / (self._mass * G0_MPS2)
        weight = self._mass * -self._g_app(self.v, altitude)[2]
        v_stall2 = stall.speed_1g_cas_mps**2 * np.abs(n) * weight / stall.weight_n
        phi = self.bank
        # Fast path: every comparison with a NaN is False, so "inside" catches NaN too.
        inside = (
            (agl >= lim.floor_agl_m)
            & (np.degrees(alpha) <= stall.alpha_deg)
            & (cas * cas >= v_stall2)
            & (cas <= lim.vne_cas_mps)
            & (np.abs(n) <= lim.fail_load_factor)
            & (np.abs(phi) <= math.radians(lim.fail_bank_deg))
            & np.isfinite(self.p[0] + self.p[1] + self.v[0] + self.v[1])
        )
        new = alive & ~inside.all(axis=1)
        if not new.any():
            return
        finite = np.isfinite(self.p).all(0) & np.isfinite(self.v).all(0) & np.isfinite(n + phi)
        for r in np.flatnonzero(new):  # only the runs that fail now: rare
            i = int(np.flatnonzero(~inside[r])[0])
            reason, detail = envelope_failure(
                lim,
                stall,
                float(weight[r, i]),
                float(agl[r, i]),
                float(alpha[r, i]),
                float(cas[r, i]),
                float(n[r, i]),
                float(phi[r, i]),
                bool(finite[r, i]),
            ) or ("nan", "non-finite state")
            self._failures[r] = {
                "reason": reason,
                "time_s": t,
                "aircraft": f"UAV{i}",
                "detail": detail,
            }
        self._failed |= new
