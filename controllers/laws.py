"""Formation control laws: the traditional law (Eq. 9) and the coupled delayed law (Eq. 11).

With ``F = [f_p I3, f_v I3]`` (Sec. 5: ``f_p = 0.02``, ``f_v = 0.1``) the coupled law reads
``u_i(t) = -F [a sum_j Lambda_ij (rho_i(t - tau) - rho_j(t - tau)) + K_i rho_i(t - tau)]``,
i.e. ``u = -(Pi kron F) rho(t - tau)`` with ``Pi`` from
:meth:`controllers.topology.Topology.coupling_matrix`. The traditional law of Eq. 9,
``u_i = -K_i F rho_i``, is the case ``a = 0``.
"""

from __future__ import annotations

import numpy as np

from controllers.model import N_AXES


def apply_f(rho: np.ndarray, position_gain: float, velocity_gain: float) -> np.ndarray:
    """Apply ``F = [f_p I3, f_v I3]`` of Sec. 5 to states ``(..., 6)``, giving ``(..., 3)``."""
    return position_gain * rho[..., :N_AXES] + velocity_gain * rho[..., N_AXES:]


def formation_errors(x: np.ndarray, xhat: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """``rho_i = x_i - xhat_0i - f_i`` of Eq. 8, for any leading batch shape.

    Parameters
    ----------
    x : numpy.ndarray
        ``(..., N, 6)`` follower states.
    xhat : numpy.ndarray
        ``(..., N, 6)`` their observers' leader estimates.
    offsets : numpy.ndarray
        ``(N, 6)`` desired relative states ``f_i`` (Table 2, zero velocity offsets).

    Returns
    -------
    numpy.ndarray
        ``(..., N, 6)`` formation errors.
    """
    return x - xhat - offsets


def coupled_command(
    pi: np.ndarray,
    position_gain: float,
    velocity_gain: float,
    rho_received: np.ndarray,
    available: np.ndarray,
    own_rho: np.ndarray | None = None,
) -> np.ndarray:
    """Coupled delayed law of Eq. 11 over received (already delayed) errors.

    Parameters
    ----------
    pi : numpy.ndarray
        ``(N, N)`` coupling matrix ``Pi`` (Eq. 13).
    position_gain, velocity_gain : float
        The blocks ``f_p``, ``f_v`` of ``F``.
    rho_received : numpy.ndarray
        Errors as the receivers have them now. ``(R, N, 6)`` when every link of a run has the
        same delay: ``rho_j(t - tau)``. ``(R, N, N, 6)`` for per-link delays:
        ``[r, i, j]`` is ``rho_j(t - tau_ij)`` at receiver ``i`` (its own on the diagonal).
    available : numpy.ndarray
        ``(R,)`` or ``(R, N, N)`` bool, matching ``rho_received``; a link with no message yet
        contributes nothing (zero command before ``t = tau``, Sec. 5.2, Fig. 15).
    own_rho : numpy.ndarray, optional
        ``(R, N, 6)``: the error each follower uses for itself instead of its delayed own
        message. The delay-unaware variant of Fig. 14 passes ``x_i(t) - xhat_0i(t - tau) - f_i``.

    Returns
    -------
    numpy.ndarray
        ``(R, N, 3)`` acceleration commands in m/s^2.
    """
    per_link = rho_received.ndim == 4
    if own_rho is not None and per_link:
        rho_received = rho_received.copy()
        idx = np.arange(rho_received.shape[1])
        rho_received[:, idx, idx] = own_rho
    f_rho = apply_f(rho_received, position_gain, velocity_gain)
    if per_link:
        return -np.einsum("ij,rijc->ric", pi, f_rho * available[..., None])
    u = pi @ f_rho
    if own_rho is not None:
        u += np.diag(pi)[:, None] * apply_f(own_rho - rho_received, position_gain, velocity_gain)
    return -u * available[:, None, None]


class CoupledLaw:
    """Eq. 11 as one operator ``-(Pi kron F)``, formed once for a loop that applies it per step.

    Calling it equals :func:`coupled_command` with the same ``pi`` and gains (the per-link and
    delay-unaware forms are delegated to it); the common form, one delay per run, is a single
    ``(1 x 6N) @ (6N x 3N)`` product per run.

    Parameters
    ----------
    pi : numpy.ndarray
        ``(N, N)`` coupling matrix ``Pi`` (Eq. 13).
    position_gain, velocity_gain : float
        The blocks ``f_p``, ``f_v`` of ``F``.
    """

    def __init__(self, pi: np.ndarray, position_gain: float, velocity_gain: float) -> None:
        self.pi, self.position_gain, self.velocity_gain = pi, position_gain, velocity_gain
        f = np.hstack([position_gain * np.eye(N_AXES), velocity_gain * np.eye(N_AXES)])
        self._gain_t = np.ascontiguousarray(-np.kron(pi, f).T)

    def __call__(
        self, rho_received: np.ndarray, available: np.ndarray, own_rho: np.ndarray | None = None
    ) -> np.ndarray:
        """``(R, N, 3)`` commands from received errors; arguments as for :func:`coupled_command`."""
        if rho_received.ndim == 4 or own_rho is not None:
            return coupled_command(
                self.pi, self.position_gain, self.velocity_gain, rho_received, available, own_rho
            )
        runs, n = rho_received.shape[:2]
        u = rho_received.reshape(runs, 1, 6 * n) @ self._gain_t
        u *= available[:, None, None]
        return u.reshape(runs, n, N_AXES)
