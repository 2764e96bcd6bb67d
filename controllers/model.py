"""Double-integrator UAV model of Eq. 1 / Appendix A (Eq. A4-A5).

Each UAV has the state ``x_i = [p_i; v_i]`` in R^6 (ENU position in m, velocity in m/s) and the
input ``u_i`` in R^3 (Earth-frame acceleration in m/s^2): ``x_i' = A x_i + B u_i`` with
``A = [[0, I3], [0, 0]]`` and ``B = [[0], [I3]]``. The leader obeys ``x_0' = A x_0``.

The three axes decouple: the stability analysis works on the per-axis pair ``(p, v)`` with
``A2 = [[0, 1], [0, 0]]`` and ``b2 = [0, 1]^T``; arrays of states keep the last axis as
``[px, py, pz, vx, vy, vz]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

N_AXES = 3
STATE_DIM = 6


def state_matrices() -> tuple[np.ndarray, np.ndarray]:
    """Return ``(A, B)`` of Eq. 1 (6x6 and 6x3).

    Returns
    -------
    tuple of numpy.ndarray
        ``A = [[0, I3], [0, 0]]`` and ``B = [[0], [I3]]`` (Eq. A5).
    """
    a = np.zeros((STATE_DIM, STATE_DIM))
    a[:N_AXES, N_AXES:] = np.eye(N_AXES)
    b = np.zeros((STATE_DIM, N_AXES))
    b[N_AXES:, :] = np.eye(N_AXES)
    return a, b


def axis_matrices() -> tuple[np.ndarray, np.ndarray]:
    """Return the per-axis pair ``(A2, b2)`` of Eq. 1 (2x2 and 2x1).

    Returns
    -------
    tuple of numpy.ndarray
        ``A2 = [[0, 1], [0, 0]]`` and ``b2 = [[0], [1]]``.
    """
    return np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])


def step_double_integrator(x: np.ndarray, u_mps2: np.ndarray, dt_s: float) -> np.ndarray:
    """Advance Eq. 1 exactly over one step with the input held constant (zero-order hold).

    Parameters
    ----------
    x : numpy.ndarray
        States ``(..., 6)``: position (m) then velocity (m/s).
    u_mps2 : numpy.ndarray
        Accelerations ``(..., 3)`` held over the step.
    dt_s : float
        Step length in s.

    Returns
    -------
    numpy.ndarray
        The states one step later, same shape as ``x``.
    """
    out = np.empty_like(x)
    out[..., :N_AXES] = x[..., :N_AXES] + x[..., N_AXES:] * dt_s + (0.5 * dt_s**2) * u_mps2
    out[..., N_AXES:] = x[..., N_AXES:] + u_mps2 * dt_s
    return out


def leader_state(x0_initial: np.ndarray, t_s: np.ndarray | float) -> np.ndarray:
    """Closed-form leader trajectory of ``x_0' = A x_0`` (constant velocity, Sec. 3).

    Parameters
    ----------
    x0_initial : numpy.ndarray
        Initial leader state ``(6,)``.
    t_s : float or numpy.ndarray
        Time(s) in s.

    Returns
    -------
    numpy.ndarray
        ``(..., 6)`` leader state at each time.
    """
    t = np.asarray(t_s, dtype=float)[..., None]
    out = np.empty((*t.shape[:-1], 2 * N_AXES))
    out[..., :N_AXES] = x0_initial[:N_AXES] + t * x0_initial[N_AXES:]
    out[..., N_AXES:] = x0_initial[N_AXES:]
    return out


MANOEUVRES = ("turn", "climb", "speed")
SUBSTEPS = 8  # integration points per control period of a manoeuvring leader's path


@dataclass(frozen=True)
class LeaderReference:
    """The leader's reference on the control grid: states ``(K+1, 6)``, accelerations ``(K+1, 3)``.

    Without manoeuvres it is ``x_0' = A x_0`` (Sec. 3) in closed form and the acceleration is
    zero; :func:`leader_reference` builds it.
    """

    dt_s: float
    states: np.ndarray
    accel_mps2: np.ndarray

    def state(self, k: int) -> np.ndarray:
        """``(6,)`` reference state at step ``k`` (the last one beyond the table)."""
        return self.states[min(k, len(self.states) - 1)]

    def accel(self, k: int) -> np.ndarray:
        """``(3,)`` reference acceleration (m/s^2, ENU) at step ``k``."""
        return self.accel_mps2[min(k, len(self.accel_mps2) - 1)]

    def at(self, t_s: float) -> np.ndarray:
        """``(6,)`` reference state at the control step nearest ``t_s``."""
        return self.state(max(0, round(t_s / self.dt_s)))


def envelope_profile(t_s: np.ndarray, start_s: float, duration_s: float, ramp_s: float):
    """Manoeuvre envelope ``s(t)`` in [0, 1] and its derivative (1/s).

    A half-cosine rise over ``ramp_s`` from ``start_s``, 1 until ``ramp_s`` before the end, a
    half-cosine fall to 0 at ``start_s + duration_s``: a rate that starts and stops smoothly
    (a bank or pitch rate the aircraft can fly).
    """
    tau = np.asarray(t_s, float) - start_s
    s, ds = np.zeros_like(tau), np.zeros_like(tau)
    rise = (tau > 0) & (tau < ramp_s)
    hold = (tau >= ramp_s) & (tau <= duration_s - ramp_s)
    fall = (tau > duration_s - ramp_s) & (tau < duration_s)
    w = np.pi / ramp_s
    s[rise] = 0.5 * (1 - np.cos(w * tau[rise]))
    ds[rise] = 0.5 * w * np.sin(w * tau[rise])
    s[hold] = 1.0
    left = duration_s - tau[fall]
    s[fall] = 0.5 * (1 - np.cos(w * left))
    ds[fall] = -0.5 * w * np.sin(w * left)
    return s, ds


def _cumulative(y: np.ndarray, h: float) -> np.ndarray:
    """Cumulative trapezoidal integral of samples ``y`` (first axis) spaced ``h``."""
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * h * (y[1:] + y[:-1]), axis=0)
    return out


def leader_reference(
    x0_initial: np.ndarray, dt_s: float, n_steps: int, manoeuvres: tuple = ()
) -> LeaderReference:
    """The leader's reference path, with manoeuvres flown from the constant-velocity path.

    Each manoeuvre ``(kind, start_s, duration_s, value, ramp_s)`` scales a rate by the
    envelope ``s(t)`` of :func:`envelope_profile`: ``turn``, the turn rate ``value`` (deg/s,
    positive to the left) of the horizontal velocity, whose heading is ``chi' = omega s(t)``;
    ``climb``, the climb rate ``value`` (m/s) added to the vertical velocity, ``v_z = v_z0 +
    value s(t)``; ``speed``, a horizontal speed change of ``value`` (m/s) over the manoeuvre,
    ``V' = value s(t) / (duration_s - ramp_s)``. The acceleration follows in closed form,
    ``a = V' e_chi + V chi' e_chi^perp + v_z' e_z``; the position is integrated on
    ``SUBSTEPS`` points per control period. Without manoeuvres it is :func:`leader_state`.

    Parameters
    ----------
    x0_initial : numpy.ndarray
        ``(6,)`` initial leader state (ENU).
    dt_s : float
        Control period in s.
    n_steps : int
        Last control step of the table.
    manoeuvres : tuple, optional
        The manoeuvres, as above.

    Returns
    -------
    LeaderReference
        States and accelerations at steps ``0..n_steps``.
    """
    x0 = np.asarray(x0_initial, float)
    t = np.arange(n_steps + 1) * dt_s
    if not manoeuvres:
        return LeaderReference(dt_s, leader_state(x0, t), np.zeros((n_steps + 1, N_AXES)))
    h = dt_s / SUBSTEPS
    tf = np.arange(n_steps * SUBSTEPS + 1) * h
    omega, vdot, vz, azd = (np.zeros_like(tf) for _ in range(4))
    for kind, start_s, duration_s, value, ramp_s in manoeuvres:
        s, ds = envelope_profile(tf, start_s, duration_s, ramp_s)
        if kind == "turn":
            omega += np.radians(value) * s
        elif kind == "climb":
            vz += value * s
            azd += value * ds
        else:
            vdot += value * s / (duration_s - ramp_s)
    speed = np.hypot(x0[3], x0[4]) + _cumulative(vdot, h)
    chi = np.arctan2(x0[4], x0[3]) + _cumulative(omega, h)
    e = np.stack([np.cos(chi), np.sin(chi)], axis=1)
    e_perp = np.stack([-np.sin(chi), np.cos(chi)], axis=1)
    v = np.column_stack([speed[:, None] * e, x0[5] + vz])
    a = np.column_stack([vdot[:, None] * e + (speed * omega)[:, None] * e_perp, azd])
    p = x0[:N_AXES] + _cumulative(v, h)
    states = np.hstack([p, v])[::SUBSTEPS]
    return LeaderReference(dt_s, states, a[::SUBSTEPS])
