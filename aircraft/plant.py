"""The JSBSim plant of the simulation loop: a leader and N followers, each its own FDM.

It has the interface of :class:`validation.plants.Plant` (``measure``/``advance``) so the same
observer, controller and delay lines drive it. The leader flies its constant-velocity reference
``x_0' = A x_0`` on its own autopilot (:func:`aircraft.inner_loops.leader_command`); followers
fly the formation commands. All aircraft go through the Appendix A inversion and the inner
loops. Every aircraft is checked against its failure limits after every control period; leaving
the envelope raises :class:`aircraft.envelope.EnvelopeExceeded`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aircraft.adapter import JSBSimAircraft
from aircraft.config import AircraftConfig
from aircraft.envelope import EnvelopeExceeded
from aircraft.frames import EnuFrame
from aircraft.inner_loops import InnerLoops, leader_command

ORIGIN_LAT_RAD = math.radians(47.0)  # ENU origin of every run (over flat terrain at sea level)
ORIGIN_LON_RAD = math.radians(8.0)


@dataclass(frozen=True)
class GustSetup:
    """1-cosine gust for the JSBSim run: wind vector (ENU), start and duration, who gets it."""

    vector_enu_mps: tuple[float, float, float]
    start_s: float
    duration_s: float
    on_leader: bool


@dataclass(frozen=True)
class TurbulenceSetup:
    """Dryden turbulence through JSBSim: ``milspec`` or ``tustin``, severity index, 20 ft wind."""

    kind: str
    severity: int
    wind_20ft_mps: float


class JSBSimPlant:
    """Leader + followers on JSBSim, stepped at the control period.

    Parameters
    ----------
    config : AircraftConfig
        The aircraft type flown by every UAV.
    leader_x0 : numpy.ndarray
        ``(6,)`` leader initial state (ENU); its reference is ``x_0(t) = x_0 + t [v_0; 0]``.
    followers_x : numpy.ndarray
        ``(N, 6)`` follower initial states.
    dt_s : float
        Control period; must be an integer multiple of ``fdm_dt_s``.
    fdm_dt_s : float
        JSBSim integration step.
    seeds : list of int
        One JSBSim random seed per aircraft (leader first).
    gust, turbulence : optional
        Disturbances applied through JSBSim itself.
    """

    name = "jsbsim"

    def __init__(
        self,
        config: AircraftConfig,
        leader_x0: np.ndarray,
        followers_x: np.ndarray,
        dt_s: float,
        fdm_dt_s: float,
        seeds: list[int],
        gust: GustSetup | None = None,
        turbulence: TurbulenceSetup | None = None,
    ) -> None:
        ratio = dt_s / fdm_dt_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"control period {dt_s} s is not an integer multiple of the JSBSim step "
                f"{fdm_dt_s} s"
            )
        self._steps = round(ratio)
        self._dt = dt_s
        self.config = config
        states = np.vstack([leader_x0[None], followers_x])
        self._ref0 = np.array(leader_x0, float)
        # ENU z = 0 sits so that the leader starts at the aircraft's trim altitude.
        self.frame = EnuFrame(ORIGIN_LAT_RAD, ORIGIN_LON_RAD, config.trim.altitude_m - leader_x0[2])
        self.aircraft: list[JSBSimAircraft] = []
        self.loops: list[InnerLoops] = []
        for i, x in enumerate(states):
            lat, lon, h = self.frame.to_geodetic(x[:3])
            speed = float(np.linalg.norm(x[3:]))
            heading = math.atan2(x[3], x[4])  # from north, clockwise
            ac = JSBSimAircraft(
                config.model,
                fdm_dt_s,
                lat,
                lon,
                h,
                speed,
                heading,
                config.trim.mixture,
                seeds[i],
                config.trim.payload_kg,
            )
            if turbulence is not None and turbulence.kind != "none":
                ac.set_turbulence(turbulence.kind, turbulence.severity, turbulence.wind_20ft_mps)
            if gust is not None and (i > 0 or gust.on_leader):
                ac.arm_gust(np.array(gust.vector_enu_mps), gust.duration_s)
            self.aircraft.append(ac)
            self.loops.append(InnerLoops(config, ac.trim_controls, dt_s, ac.gravity_mps2))
        self._gust_step = None if gust is None else round(gust.start_s / dt_s)
        self._gusted = [i > 0 or (gust is not None and gust.on_leader) for i in range(len(states))]
        self._k = 0
        self._log: list[list[tuple]] = []
        self._x = np.empty((len(states), 6))
        self._read()

    def _read(self) -> None:
        t = self._k * self._dt
        for i, ac in enumerate(self.aircraft):
            s = ac.read()
            self._x[i, :3] = self.frame.from_geodetic(s.lat_rad, s.lon_rad, s.alt_m)
            self._x[i, 3:] = s.v_enu_mps
            self._check(i, s, t)

    def _check(self, i: int, s, t: float) -> None:
        lim = self.config.limits
        alpha_deg, bank_deg = math.degrees(s.alpha_rad), math.degrees(s.phi_rad)
        total = (
            s.alt_m + s.airspeed_mps + s.alpha_rad + s.load_factor + s.phi_rad + sum(s.v_enu_mps)
        )
        if (
            math.isfinite(total)
            and s.agl_m >= lim.floor_agl_m
            and alpha_deg <= lim.fail_alpha_deg
            and lim.fail_speed_min_mps <= s.airspeed_mps <= lim.fail_speed_max_mps
            and abs(s.load_factor) <= lim.fail_load_factor
            and abs(bank_deg) <= lim.fail_bank_deg
        ):
            return
        checks = (
            ("nan", not math.isfinite(total), "non-finite state"),
            ("ground", s.agl_m < lim.floor_agl_m, f"{s.agl_m:.1f} m above ground"),
            ("stall", alpha_deg > lim.fail_alpha_deg, f"alpha {alpha_deg:.1f} deg"),
            (
                "stall",
                s.airspeed_mps < lim.fail_speed_min_mps,
                f"airspeed {s.airspeed_mps:.1f} m/s",
            ),
            (
                "overspeed",
                s.airspeed_mps > lim.fail_speed_max_mps,
                f"airspeed {s.airspeed_mps:.1f} m/s",
            ),
            ("load_factor", abs(s.load_factor) > lim.fail_load_factor, f"n = {s.load_factor:.2f}"),
            ("bank", abs(bank_deg) > lim.fail_bank_deg, f"bank {bank_deg:.0f} deg"),
        )
        reason, _, detail = next(c for c in checks if c[1])
        raise EnvelopeExceeded(reason, t, f"UAV{i}", detail)

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """Follower states ``(1, N, 6)`` and leader state ``(1, 6)`` (ENU, inertial)."""
        return self._x[None, 1:].copy(), self._x[None, 0].copy()

    def advance(self, u_mps2: np.ndarray) -> None:
        """Fly one control period: leader autopilot, followers' commands, inner loops, JSBSim."""
        if u_mps2.shape[0] != 1:
            raise ValueError("the JSBSim plant flies one run at a time")
        t = self._k * self._dt
        ref = self._ref0[:3] + t * self._ref0[3:]
        lead = self.config.leader
        x0 = self._x[0]
        commands = [
            leader_command(
                x0[:3], x0[3:], ref, self._ref0[3:], lead.position_gain, lead.velocity_gain
            )
        ]
        commands += [tuple(row) for row in u_mps2[0].tolist()]
        if self._k == self._gust_step:
            for ac, gusted in zip(self.aircraft, self._gusted, strict=True):
                if gusted:
                    ac.start_gust()
        rows = []
        for ac, loops, u in zip(self.aircraft, self.loops, commands, strict=True):
            s = ac.state
            controls = loops.step(u, s)
            ac.write_controls(*controls)
            rows.append(
                (
                    *u,
                    *s.specific_force_enu_mps2,
                    ac.gravity_mps2,
                    loops.clipped,
                    loops.clip_mps2,
                    s.phi_rad,
                    s.alpha_rad,
                    s.load_factor,
                    controls[3],
                    s.airspeed_mps,
                )
            )
        self._log.append(rows)
        for ac in self.aircraft:
            ac.run(self._steps)
        self._k += 1
        self._read()

    def extras(self) -> dict[str, np.ndarray]:
        """Per-step logs, ``(K, N+1, ...)``, leader first.

        Commanded and achieved acceleration (specific force plus gravity, ENU), whether and by
        how much the envelope clipped the command, bank, alpha, load factor, throttle, airspeed.
        """
        log = np.array(self._log, dtype=float).reshape(len(self._log), len(self.aircraft), 14)
        achieved = log[..., 3:6].copy()
        achieved[..., 2] -= log[..., 6]
        names = (
            "clipped",
            "clip_mps2",
            "bank_rad",
            "alpha_rad",
            "load_factor",
            "throttle",
            "airspeed_mps",
        )
        out = {"u_mps2": log[..., 0:3], "achieved_mps2": achieved}
        out.update({name: log[..., 7 + j] for j, name in enumerate(names)})
        out["clipped"] = out["clipped"].astype(bool)
        return out

    def close(self) -> None:
        """Release every FDM."""
        for ac in self.aircraft:
            ac.close()
