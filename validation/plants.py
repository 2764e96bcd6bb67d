"""Plants stepped by the simulation loop: the ideal double integrator of Eq. 1.

A plant exposes ``measure() -> (x, x0)`` (followers ``(R, N, 6)``, leader ``(R, 6)``, ENU,
inertial) and ``advance(u_mps2)`` (one control period with the command held). The loop in
:mod:`validation.simulate` knows nothing else about it, so a JSBSim plant plugs in unchanged.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from controllers.model import step_double_integrator
from validation.scenario import GustSpec, Scenario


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


class IdealPlant:
    """Double integrators of Eq. 1 stepped exactly (zero-order hold), with a wind gust.

    The gust is the documented equivalent of a wind of speed ``w(t)`` in an air mass that carries
    the vehicle: the commanded acceleration acts on the air-relative velocity ``v_a``, and the
    inertial state is ``p' = v_a + w(t)``, ``v = v_a + w(t)``. Position is integrated with the
    closed-form gust integral, so the step is exact.

    Parameters
    ----------
    scenario : Scenario
        Initial states, time grid and gust.
    n_runs : int, optional
        Number of identical runs stepped together (batch axis ``R``).
    """

    name = "ideal"

    def __init__(self, scenario: Scenario, n_runs: int = 1) -> None:
        self._dt = scenario.dt_s
        self._k = 0
        self._gust = scenario.gust
        direction = np.array(scenario.gust.direction, dtype=float)
        norm = np.linalg.norm(direction)
        self._dir = direction / norm if norm > 0 else direction
        self._x0_initial = scenario.leader_initial()
        self._x0_rate = np.concatenate([self._x0_initial[3:], np.zeros(3)])
        self._x_air = np.repeat(scenario.followers_initial()[None], n_runs, axis=0)
        self._n_runs = n_runs

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """Inertial follower and leader states at the current step."""
        t = self._k * self._dt
        x0 = self._x0_initial + t * self._x0_rate  # x_0' = A x_0, closed form
        x = self._x_air
        if self._gust.amplitude_mps != 0:
            drift = one_minus_cosine_integral_m(t, self._gust) * self._dir
            wind = np.concatenate([drift, one_minus_cosine_mps(t, self._gust) * self._dir])
            x = x + wind
            if self._gust.apply_to_leader:
                x0 = x0 + wind
        return x, np.broadcast_to(x0, (self._n_runs, 6))

    def advance(self, u_mps2: np.ndarray) -> None:
        """Step every follower exactly over one control period."""
        self._x_air = step_double_integrator(self._x_air, u_mps2, self._dt)
        self._k += 1
