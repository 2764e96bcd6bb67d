"""The JSBSim plant of the simulation loop: a leader and N followers, each its own FDM.

It has the interface of :class:`validation.loop.plants.Plant` (``measure``/``advance``) so the same
observer, controller and delay lines drive it. The leader flies its constant-velocity reference
``x_0' = A x_0`` on its own autopilot (:func:`aircraft.inner_loops.leader_command`); followers
fly the formation commands. All aircraft go through the Appendix A inversion and the inner
loops. Every aircraft is checked against its failure limits after every control period
(:func:`aircraft.envelope.envelope_failure`); leaving the envelope raises
:class:`aircraft.envelope.EnvelopeExceeded`. A steady wind (:class:`aircraft.wind.SteadyWind`)
is JSBSim's ``atmosphere/wind-*``, each aircraft trimmed in it; with a profile in height it is
set at each aircraft's height every control period.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from wingman.aircraft.adapter import M_PER_FT, JSBSimAircraft
from wingman.aircraft.config import AircraftConfig
from wingman.aircraft.envelope import EnvelopeExceeded, envelope_failure
from wingman.aircraft.frames import EnuFrame
from wingman.aircraft.gust import GustFront
from wingman.aircraft.inner_loops import InnerLoops, leader_command, system_parameters
from wingman.aircraft.wind import SteadyWind

if TYPE_CHECKING:
    from wingman.aircraft.config import LoadingSpec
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


def loaded(config: AircraftConfig, mass_factor: float = 1.0) -> LoadingSpec:
    """The airframe's ``[loading]`` at ``mass_factor`` times its mass.

    A heavier aircraft carries the difference on its first seat; a lighter one takes it off
    the seats in order (then off the tanks), down to empty.

    Raises
    ------
    ValueError
        The loading's payload and fuel are less than the mass to take off.
    """
    loading = config.loading
    if mass_factor == 1.0 or not loading.payload_kg:
        return loading
    extra = (mass_factor - 1.0) * loading.mass_kg
    seats, fuel = list(loading.payload_kg), list(loading.fuel_kg)
    if extra >= 0:
        seats[0] += extra
    else:
        take = -extra
        for masses in (seats, fuel):
            for i, kg in enumerate(masses):
                off = min(kg, take)
                masses[i], take = kg - off, take - off
        if take > 1e-9:
            raise ValueError(
                f"{config.name}: mass factor {mass_factor:g} takes off more than payload and fuel"
            )
    return dataclasses.replace(
        loading, payload_kg=tuple(seats), fuel_kg=tuple(fuel), mass_kg=loading.mass_kg * mass_factor
    )


INNER_LOOPS = ("system", "python")
# per aircraft and control period, see JSBSimPlant.extras: the command, then the inner loops'
# report (adapter.REPORT_KEYS), then the sample at the period's start
LOG_FIELDS = (
    "u_east", "u_north", "u_up", "f_east", "f_north", "f_up", "clipped", "clip_mps2",
    "throttle", "elevator_rad", "aileron_rad", "rudder_rad", "a_t_c_mps2", "n_c", "phi_c_rad",
    "beta_rad", "pitch_rad", "turb_east", "turb_north", "turb_up", "wind_east", "wind_north",
    "wind_up", "steady_east", "steady_north", "steady_up", "airspeed_mps", "alpha_rad",
    "load_factor", "bank_rad", "cas_mps", "v_east", "v_north", "v_up",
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
    wind : SteadyWind, optional
        Steady wind, taken at each aircraft's ENU height ``z`` (the scenario's heights).
    mass_factor : float, optional
        Each aircraft's mass over its ``[loading]``: the difference is added to the model's
        first point mass (the pilot's seat).
    logs : bool, optional
        Keep the per-step logs of :meth:`extras` (default); ``False`` keeps only whether the
        envelope clipped each command (``extras()["clipped"]``, all a verdict reads): the
        inner-loop system's report is not read, a tenth of a margin run's time. The Python
        reference loops (``inner_loops="python"``) always log.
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
        wind: SteadyWind | None = None,
        mass_factor: float = 1.0,
        logs: bool = True,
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
        self._wind = wind if wind is not None and not wind.calm else None
        # ENU z = 0 sits so that the leader starts at its aircraft's trim altitude.
        alt0 = configs[0].trim.altitude_m
        self.frame = EnuFrame(ORIGIN_LAT_RAD, ORIGIN_LON_RAD, alt0 - leader_x0[2])
        self.aircraft: list[JSBSimAircraft] = []
        self.loops: list[InnerLoops] = []
        try:
            self._build(
                states, configs, fdm_dt_s, seeds, gust, turbulence, inner_loops, mass_factor
            )
        except BaseException:  # a trim that fails: release the aircraft already built
            self.close()
            raise
        self._weights = [
            ac.mass_kg * ac.gravity.up_mps2 for ac in self.aircraft
        ]  # the weight the stall speed scales with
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
        self._logs = logs
        self._log: list[tuple] = []
        self._samples: list[tuple] = []
        self._read()

    def _build(
        self, states, configs, fdm_dt_s, seeds, gust, turbulence, inner_loops, mass_factor
    ) -> None:
        """Trim one FDM per aircraft at its initial state (in the wind), with its inner loops."""
        for i, x in enumerate(states):
            config = configs[i]
            lat, lon, h = self.frame.to_geodetic(x[:3])
            w = self._wind.at(x[2]) if self._wind is not None else np.zeros(3)
            v_air = x[3:] - w
            speed = float(np.linalg.norm(v_air))
            heading = math.atan2(v_air[0], v_air[1])  # from north, clockwise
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
                loaded(config, mass_factor),
                wind_enu_mps=w,
                trim_solver=config.trim.solver,
            )
            if turbulence is not None and turbulence.kind != "none":
                ac.set_turbulence(turbulence.kind, turbulence.severity, turbulence.wind_20ft_mps)
            if gust is not None and (i > 0 or gust.on_leader):
                ac.arm_gust(np.array(gust.vector_enu_mps), gust.duration_s)
            self.aircraft.append(ac)
            if inner_loops == "python":
                self.loops.append(
                    InnerLoops(config, ac.trim_controls, self._dt, ac.gravity, ac.mass_kg)
                )
            else:
                ac.engage_inner_loops(
                    system_parameters(config, ac.trim_controls, self._dt, ac.gravity, ac.mass_kg)
                )

    def _read(self) -> None:
        from_geodetic = self.frame.from_geodetic
        samples, rows = [], []
        for i, ac in enumerate(self.aircraft):
            c = self.configs[i]
            lim, stall = c.limits, c.stall
            lat, lon, alt, agl, ve, vn, vu, _, alpha, nz, phi, cas, lift = v = ac.sample()
            samples.append(v)
            rows.append((*from_geodetic(lat, lon, alt), ve, vn, vu))
            weight = self._weights[i]
            if not (
                agl >= lim.floor_agl_m
                and math.degrees(alpha) <= stall.alpha_deg
                and cas <= lim.vne_cas_mps
                and cas * cas * stall.weight_n >= abs(lift) * stall.speed_1g_cas_mps**2
                and abs(nz) <= lim.fail_load_factor
                and abs(phi) <= math.radians(lim.fail_bank_deg)
                and math.isfinite(sum(v))
            ):
                failed = envelope_failure(
                    lim, stall, weight, agl, alpha, cas, nz, phi, math.isfinite(sum(v)),
                    lift / weight,
                )  # fmt: skip
                if failed is not None:
                    raise EnvelopeExceeded(failed[0], self._k * self._dt, f"UAV{i}", failed[1])
        self._x = np.array(rows)
        self._rows, self._samples = rows, samples
        if self._wind is not None and not self._wind.uniform:
            for ac, w in zip(self.aircraft, self._wind.at(self._x[:, 2]), strict=True):
                ac.set_steady_wind(w)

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
        if self.loops:
            reports = self._fly_python(commands)
        else:
            self._fly_system(commands)
            reports = [ac.loop_report() for ac in self.aircraft] if self._logs else None
        if reports is None:  # a verdict's run: the clipped flags alone
            self._log.append([ac.clipped() for ac in self.aircraft])
        else:
            for u, report, v in zip(commands, reports, self._samples, strict=True):
                self._log.append((*u, *report, v[7], v[8], v[9], v[10], v[11], v[4], v[5], v[6]))
        self._k += 1
        self._read()

    def _fly_system(self, commands: list) -> None:
        """Commands to the inner-loop systems and one control period of JSBSim."""
        steps = self._steps
        for ac, u in zip(self.aircraft, commands, strict=True):
            ac.command(*u)
            ac.run(steps)

    def _fly_python(self, commands: list) -> list:
        """The same with the reference Python loops (``inner_loops="python"``)."""
        reports = []
        for ac, loops, u in zip(self.aircraft, self.loops, commands, strict=True):
            s = ac.read()
            controls = loops.step(u, s)
            ac.write_controls(*controls)
            f = s.specific_force_enu_mps2
            ac.run(self._steps)
            air = ac.loop_report()[12:]  # positions, sideslip, pitch and winds, as the system's
            report = (*f, loops.clipped, loops.clip_mps2, controls[3])
            reports.append((*report, *ac.loop_report()[6:9], *loops.commands, *air))
        return reports

    def extras(self) -> dict[str, np.ndarray]:
        """Per-step logs, ``(K, N+1, ...)``, leader first (the saved run's columns).

        Commanded and achieved acceleration (specific force plus the apparent gravity, ENU),
        whether and by how much the envelope clipped the command, the clipped command
        (``a_t_c_mps2``, ``n_c``, ``phi_c_rad``), bank, pitch, alpha, sideslip, load factor,
        throttle, the surface deflections (rad), true and calibrated airspeed, and the wind (ENU,
        m/s): ``wind_steady_mps``, ``wind_turbulence_mps``, ``wind_gust_mps`` (the rest of the
        total wind: JSBSim's 1-cosine gust).
        """
        n = len(self.aircraft)
        if not self._logs and not self.loops:
            return {"clipped": np.array(self._log, dtype=float).reshape(-1, n).astype(bool)}
        log = np.array(self._log, dtype=float).reshape(-1, n, len(LOG_FIELDS))
        col = {name: log[..., j] for j, name in enumerate(LOG_FIELDS)}
        velocity = (col["v_east"], col["v_north"], col["v_up"])  # (K, N+1) each
        # ApparentGravity.at of every sample at once, aircraft by aircraft: (K, N+1, 3)
        at = [ac.gravity.at([v[:, i] for v in velocity]) for i, ac in enumerate(self.aircraft)]
        gravity = np.stack([np.stack(g, axis=-1) for g in at], axis=1)
        achieved = log[..., 3:6] + gravity
        m = M_PER_FT

        def enu(east: str, north: str, down: str) -> np.ndarray:
            return np.stack([col[east] * m, col[north] * m, -col[down] * m], axis=-1)

        steady = enu("steady_east", "steady_north", "steady_up")
        turbulence = enu("turb_east", "turb_north", "turb_up")
        total = enu("wind_east", "wind_north", "wind_up")
        out = {"u_mps2": log[..., 0:3], "achieved_mps2": achieved}
        names = (
            "clip_mps2", "bank_rad", "alpha_rad", "load_factor", "throttle", "airspeed_mps",
            "cas_mps", "beta_rad", "pitch_rad", "elevator_rad", "aileron_rad", "rudder_rad",
            "a_t_c_mps2", "n_c", "phi_c_rad",
        )  # fmt: skip
        out.update({name: col[name] for name in names})
        out["clipped"] = col["clipped"].astype(bool)
        out["wind_steady_mps"] = steady
        out["wind_turbulence_mps"] = turbulence
        out["wind_gust_mps"] = total - steady - turbulence
        return out

    def close(self) -> None:
        """Release every FDM."""
        for ac in self.aircraft:
            ac.close()
