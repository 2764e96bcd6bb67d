"""Plants stepped by the simulation loop: the ideal double integrator of Eq. 1.

A plant is built from the runs' :class:`~validation.loop.parts.PlantParts` (a plant factory
is ``(PlantParts) -> Plant``) and exposes ``measure() -> (x, x0)`` (followers ``(R, N, 6)``,
leader ``(R, 6)``, ENU, inertial) and ``advance(u_mps2)`` (one control period with the command
held). The loop in :mod:`validation.loop.simulate` knows nothing else about it, so a JSBSim
plant plugs in unchanged.
"""

from __future__ import annotations

from dataclasses import asdict, replace
from typing import Protocol

import numpy as np
from wingman.aircraft.gust import GustFront
from wingman.controllers.model import leader_state, step_double_integrator
from wingman.validation.loop.parts import PlantParts
from wingman.validation.loop.scenario import GustSpec


class Plant(Protocol):
    """What the simulation loop needs from a plant."""

    name: str

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """Return follower states ``(R, N, 6)`` and leader states ``(R, 6)`` now."""
        ...

    def advance(self, u_mps2: np.ndarray) -> None:
        """Advance one control period holding the commands ``(R, N, 3)``."""
        ...


def one_minus_cosine_mps(t_s: np.ndarray | float, gust: GustSpec) -> np.ndarray:
    """Gust ``d(t) = (A/2)(1 - cos(2 pi (t - t_g) / T))`` for ``t_g < t < t_g + T`` (Sec. 5.3).

    Parameters
    ----------
    t_s : float or numpy.ndarray
        Time(s) in s.
    gust : GustSpec
        Amplitude ``A`` (m/s), start ``t_g`` and duration ``T``.

    Returns
    -------
    numpy.ndarray
        Gust speed in m/s, same shape as ``t_s``.
    """
    s = np.asarray(t_s, dtype=float) - gust.start_s
    active = (s > 0) & (s < gust.duration_s)
    return np.where(
        active, 0.5 * gust.amplitude_mps * (1 - np.cos(2 * np.pi * s / gust.duration_s)), 0.0
    )


def one_minus_cosine_integral_m(t_s: np.ndarray | float, gust: GustSpec) -> np.ndarray:
    """Closed-form integral of :func:`one_minus_cosine_mps` from 0 to ``t_s`` (m)."""
    s = np.clip(np.asarray(t_s, dtype=float) - gust.start_s, 0.0, gust.duration_s)
    period = gust.duration_s
    return 0.5 * gust.amplitude_mps * (s - period / (2 * np.pi) * np.sin(2 * np.pi * s / period))


def one_minus_cosine_double_integral(t_s: np.ndarray | float, gust: GustSpec) -> np.ndarray:
    """Closed-form double integral of :func:`one_minus_cosine_mps` from 0 to ``t_s``.

    ``(A/2)(s^2/2 + (T/2pi)^2 (cos(2 pi s/T) - 1))`` for ``0 <= s = t - t_g <= T``, then
    growing linearly with the gust's full integral ``A T / 2``.
    """
    s_all = np.asarray(t_s, dtype=float) - gust.start_s
    period, amp = gust.duration_s, 0.5 * gust.amplitude_mps
    s = np.clip(s_all, 0.0, period)
    inner = amp * (s**2 / 2 + (period / (2 * np.pi)) ** 2 * (np.cos(2 * np.pi * s / period) - 1))
    return inner + amp * period * np.maximum(s_all - period, 0.0)


class IdealPlant:
    """Double integrators of Eq. 1 stepped exactly (zero-order hold), with a 1-cosine gust.

    The plant is linear, so a run is the undisturbed double integrators plus the gust's own
    response, in closed form per aircraft from the time the gust reaches it (``GustSpec.model``):

    * ``wind``: a wind that carries the vehicle, ``p' = v_a + w``, measured ``v = v_a + w``,
      the command acting on the air-relative ``v_a`` (position offset ``int w``, velocity
      offset ``w``);
    * ``velocity_disturbance``: the paper's ``d_nu`` in the velocity dynamics, ``v' = u + d``
      (position offset ``int int d``, velocity offset ``int d``).

    The scenario's steady wind (``[wind]``) carries the vehicles the same way as a ``wind``
    gust: the state is the motion through the air, the measured position gains the drift
    ``int w(z) dt`` (trapezoidal over each step, ``w`` at each vehicle's height ``z``) and the
    measured velocity ``w(z)``. The followers start at their inertial velocity (the air-relative
    one less the wind). A uniform wind drifts every vehicle alike and so leaves the double
    integrators' relative motion as it is; a profile in height does not. The leader is its
    reference, which carries the wind itself on ``leader.reference = "air"``.

    Parameters
    ----------
    parts : PlantParts
        Initial states, time grid, gust and wind of the runs
        (:func:`validation.loop.parts.build`); with ``parts.per_run`` (a batch of search
        points, :mod:`validation.loop.batch`) each run's gust front moves through its own
        formation.
    """

    name = "ideal"

    def __init__(self, parts: PlantParts) -> None:
        self._dt = parts.dt_s
        self._k = 0
        g = parts.gust
        self._gust = g
        self._per_run = parts.per_run
        self._peak = parts.gust_peaks_mps[0]
        n, n_runs = parts.n_followers, parts.n_runs
        gusted = np.array([g.apply_to_leader] + [True] * n)
        if self._per_run:  # one front per run, over M = R x (N + 1) aircraft, leader first
            self._peak = np.repeat(parts.gust_peaks_mps, n + 1, axis=0)
            gusted = np.tile(gusted, n_runs)
        self._x0_initial = parts.leader_x
        self._reference = parts.reference
        self._x_air = np.array(parts.followers_x, float)
        self._n_runs = n_runs
        x0_at_start = (
            self._reference.at(g.start_s)[:3]
            if self._reference is not None
            else leader_state(self._x0_initial, g.start_s)[:3]
        )
        self._front = (
            GustFront(self._peak, g.start_s, g.front_speed_mps, x0_at_start, gusted)
            if np.any(self._peak)
            else None
        )
        self._gusted = gusted
        wind = parts.wind
        self._wind = None if wind.calm else wind
        if self._wind is not None:
            w0 = self._wind.at(self._x_air[..., 2])
            self._x_air = self._x_air.copy()
            self._x_air[..., 3:] -= w0
            self._drift = np.zeros_like(self._x_air[..., :3])
            self._w_now = w0

    def _disturbance(self, t_s: float) -> np.ndarray:
        """``(M, 6)`` position and velocity offsets of the gust at ``t_s``, leader first."""
        front = self._front
        out = np.zeros((len(self._gusted), 6))
        hit = ~np.isnan(front.start_s)
        if not hit.any():
            return out
        unit = replace(self._gust, amplitude_mps=1.0, start_s=0.0)  # profile of a unit gust
        since = t_s - front.start_s[hit]
        if self._gust.model == "wind":
            pos, vel = one_minus_cosine_integral_m(since, unit), one_minus_cosine_mps(since, unit)
        else:
            pos = one_minus_cosine_double_integral(since, unit)
            vel = one_minus_cosine_integral_m(since, unit)
        peak = self._peak[hit] if self._per_run else self._peak
        out[hit, :3] = pos[:, None] * peak
        out[hit, 3:] = vel[:, None] * peak
        return out

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """Inertial follower and leader states at the current step."""
        t = self._k * self._dt
        if self._reference is None:
            x0 = leader_state(self._x0_initial, t)
        else:
            x0 = self._reference.state(self._k).copy()
        x = self._x_air
        if self._wind is not None:
            x = x.copy()
            x[..., :3] += self._drift
            x[..., 3:] += self._w_now
        if self._front is not None:
            if self._per_run:
                lead = np.broadcast_to(x0[:3], (self._n_runs, 1, 3))
                positions = np.concatenate([lead, x[..., :3]], axis=1).reshape(-1, 3)
                self._front.update(t, positions)
                d = self._disturbance(t).reshape(self._n_runs, -1, 6)
                x = x + d[:, 1:]
                x0 = x0 + d[:, 0]
            else:
                positions = np.concatenate([x0[None, :3], x[0, :, :3]])  # the runs fly alike
                self._front.update(t, positions)
                d = self._disturbance(t)
                x = x + d[1:]
                x0 = x0 + d[0]
        return x, np.broadcast_to(x0, (self._n_runs, 6))

    def advance(self, u_mps2: np.ndarray) -> None:
        """Step every follower exactly over one control period."""
        self._x_air = step_double_integrator(self._x_air, u_mps2, self._dt)
        self._carry()
        self._k += 1

    def _carry(self) -> None:
        """The steady wind's drift over the step just taken (trapezoidal in the wind)."""
        if self._wind is None:
            return
        w_end = self._wind.at(self._x_air[..., 2] + self._drift[..., 2])
        self._drift = self._drift + 0.5 * self._dt * (self._w_now + w_end)
        self._w_now = w_end


class LimitedIdealPlant(IdealPlant):
    """The ideal model with an airframe's acceleration limits and, optionally, its lag.

    For the gap decomposition of the reports: the command is clipped in the path frame of each
    follower's velocity (along track to the measured thrust authority, laterally to
    ``g tan(phi_max)``, vertically to the load-factor band) and, with ``lag_s > 0``, followed by
    a first-order lag of that time constant, integrated exactly over each step.

    Parameters
    ----------
    parts : PlantParts
        As for :class:`IdealPlant`.
    authority : AuthoritySpec
        The airframe's limits (m/s^2).
    lag_s : float
        Inner-loop lag time constant (0: none).
    """

    def __init__(self, parts: PlantParts, authority, lag_s: float = 0.0) -> None:
        super().__init__(parts)
        a = authority
        self.limits = asdict(authority)  # what saturation-aware laws read
        self._lo = np.array([a.along_track_min_mps2, -a.lateral_mps2, -a.vertical_down_mps2])
        self._hi = np.array([a.along_track_max_mps2, a.lateral_mps2, a.vertical_up_mps2])
        self._lag = lag_s
        self._a = np.zeros_like(self._x_air[..., :3])
        self.name = "ideal-limited" if lag_s == 0 else "ideal-limited-lag"

    def _clip(self, u: np.ndarray) -> np.ndarray:
        v = self._x_air[..., 3:]
        t = v / np.linalg.norm(v, axis=-1, keepdims=True)
        up = np.array([0.0, 0.0, 1.0])
        left = np.cross(up, t)
        left /= np.maximum(np.linalg.norm(left, axis=-1, keepdims=True), 1e-9)
        normal = np.cross(t, left)
        frame = np.stack([t, left, normal], axis=-1)  # columns: along, left, up-normal
        local = np.clip(np.einsum("...ij,...i->...j", frame, u), self._lo, self._hi)
        return np.einsum("...ij,...j->...i", frame, local)

    def advance(self, u_mps2: np.ndarray) -> None:
        """Clip, lag and integrate one control period exactly."""
        target = self._clip(u_mps2)
        dt = self._dt
        if self._lag == 0:
            super().advance(target)
            return
        # a' = (target - a) / T over the step: exact for velocity and position too.
        decay = np.exp(-dt / self._lag)
        a0, T = self._a, self._lag
        dv = target * dt + (a0 - target) * T * (1 - decay)
        dp = (
            self._x_air[..., 3:] * dt
            + target * dt**2 / 2
            + (a0 - target) * T * (dt - T * (1 - decay))
        )
        self._x_air = self._x_air.copy()
        self._x_air[..., :3] += dp
        self._x_air[..., 3:] += dv
        self._a = target + (a0 - target) * decay
        self._carry()
        self._k += 1
