"""Double-integrator UAV model of Eq. 1 / Appendix A (Eq. A4-A5).

Each UAV has the state ``x_i = [p_i; v_i]`` in R^6 (ENU position in m, velocity in m/s) and the
input ``u_i`` in R^3 (Earth-frame acceleration in m/s^2): ``x_i' = A x_i + B u_i`` with
``A = [[0, I3], [0, 0]]`` and ``B = [[0], [I3]]``. The leader obeys ``x_0' = A x_0``.

The three axes decouple: the stability analysis works on the per-axis pair ``(p, v)`` with
``A2 = [[0, 1], [0, 0]]`` and ``b2 = [0, 1]^T``; arrays of states keep the last axis as
``[px, py, pz, vx, vy, vz]``.
"""

from __future__ import annotations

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
