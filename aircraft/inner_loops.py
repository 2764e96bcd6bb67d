"""Inner loops from the Appendix A commands to control surfaces, with envelope protection.

Per aircraft and control period, in plain Python on scalars. This is the reference: what flies
by default is the JSBSim system ``inner_loops.xml``, the same computation in C++ inside
``fdm.run()`` with the parameters of :func:`system_parameters` (a test checks that both give
the same controls on the same states).

1. Eq. A3 inverted in true wind axes (:func:`aircraft.inversion.invert`, Appendix A, Eq.
   A1-A4): the inertial command ``u`` (ENU) -> specific force ``a_t`` along the air-relative
   velocity ``v_a = v - w`` (the state's ``v_air_enu_mps``: inertial velocity minus JSBSim's
   total wind), load factor ``n`` and bank ``phi`` of the lift normal to ``v_a``.
2. Envelope protection clips the three: ``a_t`` to the measured authority and a soft speed band,
   ``n`` to ``[n_min, n_max]``, below the angle-of-attack limit and within a band that protects
   the air-path climb and dive angles and the speed floor, ``|phi| <= phi_max``; what was
   clipped is recorded (``clipped``, ``clip_mps2``: the acceleration that was not commanded).
3. Loops closed on measured quantities: bank -> aileron (PD on ``phi`` and roll rate), load factor
   -> elevator (PI on the measured normal load factor ``Nz``, pitch-rate damping), along-track
   specific force -> throttle (feed-forward plus integral on the measured specific force, in
   the same wind axes), sideslip -> rudder.
"""

from __future__ import annotations

import math

from wingman.aircraft.adapter import AircraftState
from wingman.aircraft.config import AircraftConfig
from wingman.aircraft.inversion import forward, invert, path_matrix, to_path

ALPHA_PROTECTION_PER_RAD = 5.0  # load factor taken off per rad of alpha above the limit
SPEED_PROTECTION_PER_S = 0.5  # along-track command per m/s outside the speed band
PATH_PROTECTION_PER_RAD = 2.0  # load factor per rad of path angle short of the climb/dive limit
SPEED_PITCH_PROTECTION_PER_MPS = 0.05  # load factor per m/s of speed short of the floor


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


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
    gravity_mps2 : float
        Local gravity of the FDM at trim (the inversion's ``g``).
    """

    def __init__(
        self, config: AircraftConfig, trim_controls: dict, dt_s: float, gravity_mps2: float
    ) -> None:
        self.g, self.lim, self.auth = config.gains, config.limits, config.authority
        self.trim = dict(trim_controls)
        self.dt = dt_s
        self._i_load = 0.0
        self._i_thrust = 0.0
        self._i_lat = 0.0
        self._i_up = 0.0
        self.gravity = gravity_mps2
        self.clipped = False
        self.clip_mps2 = 0.0
        self.commands = (0.0, 1.0, 0.0)

    def _load_band(self, s: AircraftState, phi_c: float, a_t: float) -> tuple[float, float]:
        """Allowed load factor: structural band, alpha limit, path angle and speed floor.

        The path-angle band gives the speed priority over the climb, as a total-energy
        controller does: ``dV/dt = a_t - g sin(gamma)`` and ``a_t`` cannot exceed the thrust
        authority, so the climb is limited to ``sin(gamma) <= (a_t,max - dV/dt_wanted) / g``
        (a descent when more acceleration is wanted than thrust gives) and a hard deceleration
        gets no dive. The band is enforced around
        ``n_level = cos(gamma) / cos(phi)``, the load factor that holds the path angle.
        ``V`` is the airspeed and ``gamma`` the air-path angle of ``v_a`` (the airspeed equation
        of Appendix A in air that does not accelerate).
        """
        lim, auth, v, g = self.lim, self.auth, s.v_air_enu_mps, self.gravity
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
        n_level = math.cos(gamma) / max(0.2, math.cos(phi_c))
        alpha_room = math.radians(lim.alpha_max_deg) - s.alpha_rad
        hi = min(
            lim.load_factor_max,
            s.load_factor + ALPHA_PROTECTION_PER_RAD * alpha_room,
            n_level + PATH_PROTECTION_PER_RAD * (gamma_hi - gamma),
            n_level - SPEED_PITCH_PROTECTION_PER_MPS * (lim.speed_min_mps - s.airspeed_mps),
        )
        lo = max(
            lim.load_factor_min,
            n_level - PATH_PROTECTION_PER_RAD * (gamma - gamma_lo),
            n_level + SPEED_PITCH_PROTECTION_PER_MPS * (s.airspeed_mps - lim.speed_max_mps),
        )
        return min(lo, lim.load_factor_max), max(hi, lim.load_factor_min)

    def step(self, u_enu_mps2, s: AircraftState) -> tuple[float, float, float, float]:
        """Controls ``(aileron, elevator, rudder, throttle)`` that realise ``u`` (Eq. A3).

        Parameters
        ----------
        u_enu_mps2 : sequence of float
            Commanded inertial acceleration (ENU, m/s^2).
        s : AircraftState
            The aircraft's measured state; its ``v_air_enu_mps`` sets the wind axes.

        Returns
        -------
        tuple of float
            Normalised aileron, elevator, rudder and throttle commands.
        """
        lim, auth, g = self.lim, self.auth, self.g
        v = s.v_air_enu_mps
        a_t, n, phi = invert(u_enu_mps2, v, self.gravity)
        lo = max(
            auth.along_track_min_mps2, SPEED_PROTECTION_PER_S * (lim.speed_min_mps - s.airspeed_mps)
        )
        hi = min(
            auth.along_track_max_mps2, SPEED_PROTECTION_PER_S * (lim.speed_max_mps - s.airspeed_mps)
        )
        a_t_c = _clip(a_t, lo, max(lo, hi))
        bank_max = math.radians(lim.bank_max_deg)
        phi_c = _clip(phi, -bank_max, bank_max)
        n_lo, n_hi = self._load_band(s, phi_c, a_t)
        n_c = _clip(n, n_lo, n_hi)
        self.clipped = a_t_c != a_t or n_c != n or phi_c != phi
        if self.clipped:
            du = forward(a_t_c, n_c, phi_c, v, self.gravity) - forward(a_t, n, phi, v, self.gravity)
            self.clip_mps2 = math.sqrt(float(du @ du))
        else:
            self.clip_mps2 = 0.0
        self.commands = (a_t_c, n_c, phi_c)
        dt = self.dt

        # Lift vector (left, up) in the wind axes, measured from the specific force; integral
        # action on its error makes the achieved acceleration match the command at low frequency.
        a_t_meas, a_l_meas, a_n_meas = to_path(path_matrix(v), s.specific_force_enu_mps2)
        lift = n_c * self.gravity
        a_l_c, a_n_c = -lift * math.sin(phi_c), lift * math.cos(phi_c)
        if not self.clipped:
            self._i_lat += (a_l_c - a_l_meas) * dt
            self._i_up += (a_n_c - a_n_meas) * dt
        a_l_c += g.lift_i * self._i_lat
        a_n_c += g.lift_i * self._i_up
        phi_c = _clip(math.atan2(-a_l_c, a_n_c), -bank_max, bank_max)
        n_c = _clip(math.hypot(a_l_c, a_n_c) / self.gravity, n_lo, n_hi)

        trim = self.trim
        aileron = trim["aileron"] + g.bank_p * (phi_c - s.phi_rad) - g.roll_rate_d * s.p_rad_s
        e_n = n_c - s.load_factor
        elevator = (
            trim["elevator"] - g.load_p * e_n - g.load_i * self._i_load + g.pitch_rate_d * s.q_rad_s
        )
        if -1.0 < elevator < 1.0:  # integrate only while the elevator is not saturated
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


def system_parameters(
    config: AircraftConfig, trim_controls: dict, dt_s: float, gravity_mps2: float
) -> dict[str, float]:
    """Parameters of the JSBSim inner-loop system (``inner_loops.xml``) for one aircraft.

    The system computes what :meth:`InnerLoops.step` computes, with these values; the keys are
    its ``wingman/param/...`` properties.
    """
    g, lim, auth = config.gains, config.limits, config.authority
    return {
        "g-mps2": gravity_mps2,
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
        "speed-min-mps": lim.speed_min_mps,
        "speed-max-mps": lim.speed_max_mps,
        "climb-max-rad": math.radians(lim.climb_max_deg),
        "dive-max-rad": math.radians(lim.dive_max_deg),
        "alpha-protection-per-rad": ALPHA_PROTECTION_PER_RAD,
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
