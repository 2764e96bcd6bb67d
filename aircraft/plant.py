"""The JSBSim plant of the simulation loop: a leader and N followers, each its own FDM.

It has the interface of :class:`validation.loop.plants.Plant` (``measure``/``advance``) so the same
observer, controller and delay lines drive it. The leader flies its constant-velocity reference
``x_0' = A x_0`` on its own autopilot (:func:`aircraft.inner_loops.leader_command`); followers
fly the formation commands. All aircraft go through the Appendix A inversion and the inner
loops. Every aircraft is checked against its failure limits after every control period; leaving
the envelope raises :class:`aircraft.envelope.EnvelopeExceeded`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from wingman.aircraft.adapter import JSBSimAircraft
from wingman.aircraft.config import AircraftConfig
from wingman.aircraft.envelope import EnvelopeExceeded
from wingman.aircraft.frames import EnuFrame
from wingman.aircraft.gust import GustFront
from wingman.aircraft.inner_loops import InnerLoops, leader_command, system_parameters

if TYPE_CHECKING:
    from wingman.controllers.model import LeaderReference

ORIGIN_LAT_RAD = math.radians(47.0)  # ENU origin of every run (over flat terrain at sea level)
ORIGIN_LON_RAD = math.radians(8.0)


@dataclass(frozen=True)
class GustSetup:
    """1-cosine gust for the JSBSim run: peak wind vector (ENU), start, duration, who gets it.

    ``front_speed_mps > 0`` makes it a front moving through the formation
    (:class:`aircraft.gust.GustFront`).
    """

    vector_enu_mps: tuple[float, float, float]
    start_s: float
    duration_s: float
    on_leader: bool
    front_speed_mps: float = 0.0


@dataclass(frozen=True)
class TurbulenceSetup:
    """Dryden turbulence through JSBSim: ``milspec`` or ``tustin``, severity index, 20 ft wind."""

    kind: str
    severity: int
    wind_20ft_mps: float


INNER_LOOPS = ("system", "python")
LOG_FIELDS = (  # per aircraft and control period, see JSBSimPlant.extras
    "u_east", "u_north", "u_up", "f_east", "f_north", "f_up", "clipped", "clip_mps2",
    "throttle", "airspeed_mps", "alpha_rad", "load_factor", "bank_rad",
)  # fmt: skip


class JSBSimPlant:
    """Leader + followers on JSBSim, stepped at the control period.

    Parameters
    ----------
    config : AircraftConfig or list of AircraftConfig
        The aircraft type flown by every UAV, or one per UAV, the leader first (a mixed fleet).
    leader_x0 : numpy.ndarray
        ``(6,)`` leader initial state (ENU); its reference is ``x_0(t) = x_0 + t [v_0; 0]``,
        or ``reference``.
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
    inner_loops : {"system", "python"}, optional
        ``system`` (default): the inner loops run inside JSBSim as the system of
        ``aircraft/inner_loops.xml``, and Python only writes each acceleration command;
        ``python``: the reference :class:`InnerLoops`, which computes the same controls
        (checked to 1e-12 in the tests) at about twice the cost (``benchmarks/bench_flight.py``).
    reference : LeaderReference, optional
        A manoeuvring leader's reference (:func:`controllers.model.leader_reference`): its
        autopilot tracks those states with the reference acceleration as feed-forward.
    """

    name = "jsbsim"

    def __init__(
        self,
        config: AircraftConfig | list[AircraftConfig],
        leader_x0: np.ndarray,
        followers_x: np.ndarray,
        dt_s: float,
        fdm_dt_s: float,
        seeds: list[int],
        gust: GustSetup | None = None,
        turbulence: TurbulenceSetup | None = None,
        inner_loops: str = "system",
        reference: LeaderReference | None = None,
    ) -> None:
        ratio = dt_s / fdm_dt_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"control period {dt_s} s is not an integer multiple of the JSBSim step "
                f"{fdm_dt_s} s"
            )
        if inner_loops not in INNER_LOOPS:
            raise ValueError(f"inner_loops must be one of {INNER_LOOPS}, not {inner_loops!r}")
        self._steps = round(ratio)
        self._dt = dt_s
        states = np.vstack([leader_x0[None], followers_x])
        configs = config if isinstance(config, list) else [config] * len(states)
        if len(configs) != len(states):
            raise ValueError(f"need {len(states)} aircraft configurations, got {len(configs)}")
        self.configs = configs
        self.config = configs[0]
        # what saturation-aware laws read: each follower's authority
        self.limits = {
            key: np.array([dataclasses.asdict(c.authority)[key] for c in configs[1:]])
            for key in dataclasses.asdict(configs[0].authority)
        }
        self._ref0 = tuple(float(c) for c in leader_x0)
        self._reference = reference
        # ENU z = 0 sits so that the leader starts at its aircraft's trim altitude.
        alt0 = configs[0].trim.altitude_m
        self.frame = EnuFrame(ORIGIN_LAT_RAD, ORIGIN_LON_RAD, alt0 - leader_x0[2])
        self.aircraft: list[JSBSimAircraft] = []
        self.loops: list[InnerLoops] = []
        try:
            self._build(states, configs, fdm_dt_s, seeds, gust, turbulence, inner_loops)
        except BaseException:  # a trim that fails: release the aircraft already built
            self.close()
            raise
        self._gravity = np.array([ac.gravity_mps2 for ac in self.aircraft])
        gusted = np.array(
            [i > 0 or (gust is not None and gust.on_leader) for i in range(len(states))]
        )
        self._front = None
        if gust is not None:
            self._front = GustFront(
                np.array(gust.vector_enu_mps),
                gust.start_s,
                gust.front_speed_mps,
                leader_x0[:3] + gust.start_s * leader_x0[3:]
                if reference is None
                else reference.at(gust.start_s)[:3],
                gusted,
            )
        self._k = 0
        self._log: list[tuple] = []
        self._samples: list[tuple] = []
        self._read()

    def _build(self, states, configs, fdm_dt_s, seeds, gust, turbulence, inner_loops) -> None:
        """Trim one FDM per aircraft at its initial state, with its inner loops."""
        for i, x in enumerate(states):
            config = configs[i]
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
            if inner_loops == "python":
                self.loops.append(InnerLoops(config, ac.trim_controls, self._dt, ac.gravity_mps2))
            else:
                ac.engage_inner_loops(
                    system_parameters(config, ac.trim_controls, self._dt, ac.gravity_mps2)
                )

    def _read(self) -> None:
        from_geodetic = self.frame.from_geodetic
        samples, rows = [], []
        for i, ac in enumerate(self.aircraft):
            lim = self.configs[i].limits
            alpha_max = math.radians(lim.fail_alpha_deg)
            bank_max = math.radians(lim.fail_bank_deg)
            lat, lon, alt, agl, ve, vn, vu, airspeed, alpha, nz, phi = v = ac.sample()
            samples.append(v)
            rows.append((*from_geodetic(lat, lon, alt), ve, vn, vu))
            if not (
                agl >= lim.floor_agl_m
                and alpha <= alpha_max
                and lim.fail_speed_min_mps <= airspeed <= lim.fail_speed_max_mps
                and abs(nz) <= lim.fail_load_factor
                and abs(phi) <= bank_max
                and math.isfinite(sum(v))
            ):
                self._fail(i, v, self._k * self._dt)
        self._x = np.array(rows)
        self._rows, self._samples = rows, samples

    def _fail(self, i: int, sample: tuple, t: float) -> None:
        _, _, _, agl, _, _, _, airspeed, alpha, nz, phi = sample
        lim = self.configs[i].limits
        alpha_deg, bank_deg = math.degrees(alpha), math.degrees(phi)
        finite = math.isfinite(sum(sample))
        checks = (
            ("nan", not finite, "non-finite state"),
            ("ground", agl < lim.floor_agl_m, f"{agl:.1f} m above ground"),
            ("stall", alpha_deg > lim.fail_alpha_deg, f"alpha {alpha_deg:.1f} deg"),
            ("stall", airspeed < lim.fail_speed_min_mps, f"airspeed {airspeed:.1f} m/s"),
            ("overspeed", airspeed > lim.fail_speed_max_mps, f"airspeed {airspeed:.1f} m/s"),
            ("load_factor", abs(nz) > lim.fail_load_factor, f"n = {nz:.2f}"),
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
        lead, x0 = self.config.leader, self._rows[0]
        if self._reference is None:
            p0, v0 = self._ref0[:3], self._ref0[3:]
            ref = (p0[0] + t * v0[0], p0[1] + t * v0[1], p0[2] + t * v0[2])
            leader_u = leader_command(
                x0[:3], x0[3:], ref, v0, lead.position_gain, lead.velocity_gain
            )
        else:
            state, accel = self._reference.state(self._k), self._reference.accel(self._k)
            pd = leader_command(
                x0[:3], x0[3:], state[:3], state[3:], lead.position_gain, lead.velocity_gain
            )
            leader_u = tuple(float(c) for c in np.add(pd, accel))
        commands = [leader_u, *u_mps2[0].tolist()]
        if self._front is not None:
            for i in np.flatnonzero(self._front.update(t, self._x[:, :3])):
                self.aircraft[i].start_gust()
        reports = self._fly_python(commands) if self.loops else self._fly_system(commands)
        for u, report, v in zip(commands, reports, self._samples, strict=True):
            self._log.append((*u, *report, v[7], v[8], v[9], v[10]))
        self._k += 1
        self._read()

    def _fly_system(self, commands: list) -> list:
        """Commands to the inner-loop systems, one control period of JSBSim, their reports."""
        steps = self._steps
        for ac, u in zip(self.aircraft, commands, strict=True):
            ac.command(*u)
            ac.run(steps)
        return [ac.loop_report() for ac in self.aircraft]

    def _fly_python(self, commands: list) -> list:
        """The same with the reference Python loops (``inner_loops="python"``)."""
        reports = []
        for ac, loops, u in zip(self.aircraft, self.loops, commands, strict=True):
            s = ac.read()
            controls = loops.step(u, s)
            ac.write_controls(*controls)
            f = s.specific_force_enu_mps2
            reports.append((*f, loops.clipped, loops.clip_mps2, controls[3]))
            ac.run(self._steps)
        return reports

    def extras(self) -> dict[str, np.ndarray]:
        """Per-step logs, ``(K, N+1, ...)``, leader first.

        Commanded and achieved acceleration (specific force plus gravity, ENU), whether and by
        how much the envelope clipped the command, bank, alpha, load factor, throttle, airspeed.
        """
        n = len(self.aircraft)
        log = np.array(self._log, dtype=float).reshape(-1, n, len(LOG_FIELDS))
        col = {name: log[..., j] for j, name in enumerate(LOG_FIELDS)}
        achieved = log[..., 3:6].copy()
        achieved[..., 2] -= self._gravity
        out = {"u_mps2": log[..., 0:3], "achieved_mps2": achieved}
        names = ("clip_mps2", "bank_rad", "alpha_rad", "load_factor", "throttle", "airspeed_mps")
        out.update({name: col[name] for name in names})
        out["clipped"] = col["clipped"].astype(bool)
        return out

    def close(self) -> None:
        """Release every FDM."""
        for ac in self.aircraft:
            ac.close()
