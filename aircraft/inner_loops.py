"""Inner loops from the Appendix A commands to control surfaces, with envelope protection.

Per aircraft and control period, in plain Python on scalars. This is the reference: what flies
by default is the JSBSim system ``inner_loops.xml``, the same computation in C++ inside
``fdm.run()`` with the parameters of :func:`system_parameters` (a test checks that both give
the same controls on the same states).

1. Eq. A3 inverted in true wind axes (:func:`aircraft.inversion.invert`, Appendix A, Eq.
   A1-A4) with the apparent gravity of the rotating Earth (:mod:`aircraft.earth`): the command
   ``u`` (ENU, relative to the Earth) -> specific force ``a_t`` along the air-relative velocity
   ``v_a = v - w`` (the state's ``v_air_enu_mps``: inertial velocity minus JSBSim's total
   wind), load factor ``n`` (units of ``G0``) and bank ``phi`` of the lift normal to ``v_a``.
2. Envelope protection clips the three: ``a_t`` to the measured authority and a soft speed band
   (calibrated airspeed), ``|phi| <= phi_max``, and ``n`` to a band built by priority
   (:meth:`InnerLoops._load_band`): first alpha and structure (the load factor the protection
   alpha gives, ``n_max``), then the speed band, then the air-path climb and dive angles, each
   kept inside the band of the ones above it, so that no lower-priority protection can pull the
   aircraft past its alpha limit; what was clipped is recorded (``clipped``, ``clip_mps2``: the
   acceleration that was not commanded).
3. Loops closed on measured quantities: bank -> aileron (PD on ``phi`` and roll rate), load factor
   -> elevator (PI on the measured normal load factor ``Nz``, pitch-rate damping), along-track
   specific force -> throttle (feed-forward plus integral on the measured specific force, in
   the same wind axes), sideslip -> rudder.
"""

from __future__ import annotations

import math

from wingman.aircraft.adapter import AircraftState
from wingman.aircraft.config import AircraftConfig
from wingman.aircraft.earth import G0_MPS2, ApparentGravity
from wingman.aircraft.inversion import forward, invert, path_matrix, to_path

ALPHA_LIMITER_GAIN = 4.0  # alpha limiter: elevator of 4x the alpha excess's own (identify's rule)
ALPHA_LEAD_S = 0.5  # the alpha limiter acts on alpha + ALPHA_LEAD_S alpha' (the pitch loop's lag)
SPEED_PROTECTION_PER_S = 0.5  # along-track command per m/s outside the speed band
PATH_PROTECTION_PER_RAD = 2.0  # load factor per rad of path angle short of the climb/dive limit
SPEED_PITCH_PROTECTION_PER_MPS = 0.05  # load factor per m/s of speed short of the floor


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def nested_band(lo: float, hi: float, outer_lo: float, outer_hi: float) -> tuple[float, float]:
    """A lower-priority band ``[lo, hi]`` kept inside a higher-priority one (``lo <= hi`` out).

    Its floor is clipped into the outer band first, then its ceiling between that floor and
    the outer ceiling: where the two bands conflict the outer one wins, and within the band
    the floor wins over the ceiling.
    """
    lo = max(outer_lo, min(outer_hi, lo))
    return lo, max(lo, min(outer_hi, hi))


class InnerLoops:
    """Inner loops of one aircraft (gains and limits from its :class:`AircraftConfig`).

    Parameters
    ----------
    config : AircraftConfig
        Gains, limits and authority.
    trim_controls : dict
        Control positions at trim (``aileron``, ``elevator``, ``rudder``, ``throttle``).
    dt_s : float
        Control period.
    gravity : ApparentGravity
        The apparent gravity near the aircraft's trim point (:mod:`aircraft.earth`).
    mass_kg : float
        The aircraft's mass (the alpha protection's lift gain).
    """

    def __init__(
        self,
        config: AircraftConfig,
        trim_controls: dict,
        dt_s: float,
        gravity: ApparentGravity,
        mass_kg: float,
    ) -> None:
        self.g, self.lim, self.auth = config.gains, config.limits, config.authority
        self.lift_gain = alpha_lift_gain(config, mass_kg)
        self.trim = dict(trim_controls)
        self.dt = dt_s
        self._i_load = 0.0
        self._i_thrust = 0.0
        self._i_lat = 0.0
        self._i_up = 0.0
        self.gravity = gravity
        self._alpha_prev: float | None = None
        self.clipped = False
        self.clip_mps2 = 0.0
        self.commands = (0.0, 1.0, 0.0)

    def _load_band(
        self, s: AircraftState, phi_c: float, a_t: float, g_up: float
    ) -> tuple[float, float]:
        """Allowed load factor, by priority: alpha and structure > speed > path angle.

        1. Alpha and structure: at most ``n_max`` and ``Nz + (CL_alpha q S / (m G0)) (alpha_max
           - alpha)``, the load factor the wing gives at the protection alpha at this dynamic
           pressure (the identified lift slope); the floor ``n_min`` gives way to the alpha
           limit (a push below ``n_min`` is how a stall is avoided).
        2. Speed (calibrated): below the floor the ceiling falls toward a push, above the
           ceiling the floor rises toward a pull, around ``n_level``.
        3. Path angle, with the speed priority of a total-energy controller:
           ``dV/dt = a_t - g sin(gamma)`` and ``a_t`` cannot exceed the thrust authority, so the
           climb is limited to ``sin(gamma) <= (a_t,max - dV/dt_wanted) / g`` (a descent when
           more acceleration is wanted than thrust gives) and a hard deceleration gets no dive.
           ``gamma`` is the air-path angle of ``v_a``.

        Each band is kept inside the one above it (:func:`nested_band`). ``n_level =
        (g / G0) cos(gamma) / cos(phi)`` is the load factor that holds the path, ``g`` the
        vertical apparent gravity.
        """
        lim, auth, v, g = self.lim, self.auth, s.v_air_enu_mps, g_up
        gamma = math.atan2(v[2], math.hypot(v[0], v[1]))
        v_dot_wanted = a_t - g * math.sin(gamma)
        gamma_hi = min(
            math.radians(lim.climb_max_deg),
            math.asin(_clip((auth.along_track_max_mps2 - v_dot_wanted) / g, -1, 1)),
        )
        gamma_lo = max(
            -math.radians(lim.dive_max_deg),
            min(0.0, math.asin(_clip((auth.along_track_min_mps2 - v_dot_wanted) / g, -1, 1))),
        )
        n_level = (g / G0_MPS2) * math.cos(gamma) / max(0.2, math.cos(phi_c))
        alpha_room = math.radians(lim.alpha_max_deg) - s.alpha_rad
        hi = min(lim.load_factor_max, s.load_factor + self.lift_gain * s.qbar_pa * alpha_room)
        lo = min(lim.load_factor_min, hi)
        cas = s.cas_mps
        lo, hi = nested_band(
            n_level + SPEED_PITCH_PROTECTION_PER_MPS * (cas - lim.speed_max_cas_mps),
            n_level - SPEED_PITCH_PROTECTION_PER_MPS * (lim.speed_min_cas_mps - cas),
            lo,
            hi,
        )
        return nested_band(
            n_level - PATH_PROTECTION_PER_RAD * (gamma - gamma_lo),
            n_level + PATH_PROTECTION_PER_RAD * (gamma_hi - gamma),
            lo,
            hi,
        )

    def step(self, u_enu_mps2, s: AircraftState) -> tuple[float, float, float, float]:
        """Controls ``(aileron, elevator, rudder, throttle)`` that realise ``u`` (Eq. A3).

        Parameters
        ----------
        u_enu_mps2 : sequence of float
            Commanded acceleration relative to the Earth (ENU, m/s^2).
        s : AircraftState
            The aircraft's measured state; its ``v_air_enu_mps`` sets the wind axes, its
            inertial velocity and gravitation the apparent gravity.

        Returns
        -------
        tuple of float
            Normalised aileron, elevator, rudder and throttle commands.
        """
        lim, auth, g = self.lim, self.auth, self.g
        v = s.v_air_enu_mps
        g_app = self.gravity.at(s.v_enu_mps, s.gravitation_mps2)
        a_t, n, phi = invert(u_enu_mps2, v, g_app)
        cas = s.cas_mps
        lo = max(auth.along_track_min_mps2, SPEED_PROTECTION_PER_S * (lim.speed_min_cas_mps - cas))
        hi = min(auth.along_track_max_mps2, SPEED_PROTECTION_PER_S * (lim.speed_max_cas_mps - cas))
        a_t_c = _clip(a_t, lo, max(lo, hi))
        bank_max = math.radians(lim.bank_max_deg)
        phi_c = _clip(phi, -bank_max, bank_max)
        n_lo, n_hi = self._load_band(s, phi_c, a_t, -g_app[2])
        n_c = _clip(n, n_lo, n_hi)
        self.clipped = a_t_c != a_t or n_c != n or phi_c != phi
        if self.clipped:
            du = forward(a_t_c, n_c, phi_c, v, g_app) - forward(a_t, n, phi, v, g_app)
            self.clip_mps2 = math.sqrt(float(du @ du))
        else:
            self.clip_mps2 = 0.0
        self.commands = (a_t_c, n_c, phi_c)
        dt = self.dt

        # Lift vector (left, up) in the wind axes, measured from the specific force; integral
        # action on its error makes the achieved acceleration match the command at low frequency.
        a_t_meas, a_l_meas, a_n_meas = to_path(path_matrix(v), s.specific_force_enu_mps2)
        lift = n_c * G0_MPS2
        a_l_c, a_n_c = -lift * math.sin(phi_c), lift * math.cos(phi_c)
        if not self.clipped:
            self._i_lat += (a_l_c - a_l_meas) * dt
            self._i_up += (a_n_c - a_n_meas) * dt
        a_l_c += g.lift_i * self._i_lat
        a_n_c += g.lift_i * self._i_up
        phi_c = _clip(math.atan2(-a_l_c, a_n_c), -bank_max, bank_max)
        n_c = _clip(math.hypot(a_l_c, a_n_c) / G0_MPS2, n_lo, n_hi)

        trim = self.trim
        aileron = trim["aileron"] + g.bank_p * (phi_c - s.phi_rad) - g.roll_rate_d * s.p_rad_s
        e_n = n_c - s.load_factor
        # The alpha limiter: nose down in proportion to the alpha beyond the protection, led by
        # its rate over the last period (the air data's alpha, so a gust's share is in it).
        rate = 0.0 if self._alpha_prev is None else (s.alpha_rad - self._alpha_prev) / dt
        self._alpha_prev = s.alpha_rad
        excess = max(0.0, s.alpha_rad + ALPHA_LEAD_S * rate - math.radians(lim.alpha_max_deg))
        elevator = (
            trim["elevator"]
            - g.load_p * e_n
            - g.load_i * self._i_load
            + g.pitch_rate_d * s.q_rad_s
            + g.alpha_p * excess
        )
        # integrate while the elevator is not saturated, and not nose-up while alpha is limited
        if -1.0 < elevator < 1.0 and (excess == 0.0 or e_n < 0.0):
            self._i_load += e_n * dt
        e_t = a_t_c - a_t_meas
        throttle = (
            trim["throttle"] + g.thrust_ff * a_t_c + g.thrust_p * e_t + g.thrust_i * self._i_thrust
        )
        if 0.0 < throttle < 1.0:
            self._i_thrust += e_t * dt
        rudder = trim["rudder"] - g.sideslip_p * s.beta_rad
        return (
            _clip(aileron, -1.0, 1.0),
            _clip(elevator, -1.0, 1.0),
            _clip(rudder, -1.0, 1.0),
            _clip(throttle, 0.0, 1.0),
        )


def leader_command(
    p_m, v_mps, p_ref_m, v_ref_mps, position_gain: float, velocity_gain: float
) -> tuple[float, float, float]:
    """The leader's own autopilot: PD tracking of its reference ``x_0' = A x_0`` (m/s^2)."""
    kp, kv = position_gain, velocity_gain
    return (
        -kp * (p_m[0] - p_ref_m[0]) - kv * (v_mps[0] - v_ref_mps[0]),
        -kp * (p_m[1] - p_ref_m[1]) - kv * (v_mps[1] - v_ref_mps[1]),
        -kp * (p_m[2] - p_ref_m[2]) - kv * (v_mps[2] - v_ref_mps[2]),
    )


def alpha_lift_gain(config: AircraftConfig, mass_kg: float) -> float:
    """``CL_alpha S / (m G0)`` (1/(Pa rad)): load factor per rad of alpha per Pa of ``q``.

    The identified lift slope of the ``[pointmass]`` table (0 when not identified: then the
    alpha protection holds only the limiter on the elevator).
    """
    pm = config.pointmass
    return pm.cl_alpha_per_rad * pm.wing_area_m2 / (mass_kg * G0_MPS2)


def system_parameters(
    config: AircraftConfig,
    trim_controls: dict,
    dt_s: float,
    gravity: ApparentGravity,
    mass_kg: float,
) -> dict[str, float]:
    """Parameters of the JSBSim inner-loop system (``inner_loops.xml``) for one aircraft.

    The system computes what :meth:`InnerLoops.step` computes, with these values; the keys are
    its ``wingman/param/...`` properties.
    """
    g, lim, auth = config.gains, config.limits, config.authority
    ge, gn, gu = gravity.static_enu_mps2
    return {
        "g-east-mps2": ge,
        "g-north-mps2": gn,
        "g-up-mps2": gu,
        "gravitation-mps2": gravity.gravitation_mps2,
        "omega-north-rad_s": gravity.omega_enu_rad_s[1],
        "omega-up-rad_s": gravity.omega_enu_rad_s[2],
        "dt-s": dt_s,
        "trim-aileron": trim_controls["aileron"],
        "trim-elevator": trim_controls["elevator"],
        "trim-rudder": trim_controls["rudder"],
        "trim-throttle": trim_controls["throttle"],
        "a-t-max-mps2": auth.along_track_max_mps2,
        "a-t-min-mps2": auth.along_track_min_mps2,
        "bank-max-rad": math.radians(lim.bank_max_deg),
        "n-max": lim.load_factor_max,
        "n-min": lim.load_factor_min,
        "alpha-max-rad": math.radians(lim.alpha_max_deg),
        "speed-min-mps": lim.speed_min_cas_mps,
        "speed-max-mps": lim.speed_max_cas_mps,
        "climb-max-rad": math.radians(lim.climb_max_deg),
        "dive-max-rad": math.radians(lim.dive_max_deg),
        "alpha-lift-gain-per-pa": alpha_lift_gain(config, mass_kg),
        "alpha-lead-s": ALPHA_LEAD_S,
        "alpha-p": g.alpha_p,
        "speed-protection-per-s": SPEED_PROTECTION_PER_S,
        "path-protection-per-rad": PATH_PROTECTION_PER_RAD,
        "speed-pitch-protection-per-mps": SPEED_PITCH_PROTECTION_PER_MPS,
        "bank-p": g.bank_p,
        "roll-rate-d": g.roll_rate_d,
        "load-p": g.load_p,
        "load-i": g.load_i,
        "pitch-rate-d": g.pitch_rate_d,
        "thrust-ff": g.thrust_ff,
        "thrust-p": g.thrust_p,
        "thrust-i": g.thrust_i,
        "sideslip-p": g.sideslip_p,
        "lift-i": g.lift_i,
    }
