r"""Predicted responses of the linear delayed loop of Eq. 13: decay rate and disturbance response.

Decay rate
----------
The slowest mode of ``rho' = M rho - N rho(t - tau)`` decays as ``exp(alpha t)``, ``alpha`` the
spectral abscissa (rightmost characteristic root), computed by the Chebyshev collocation of
:func:`controllers.stability.spectral_abscissa`, with the inner-loop lag when the loop has one.

Disturbance response
--------------------
An additive acceleration ``a_d(t)`` on each follower (per axis) enters the formation error
``sigma_i = x_i - x_0 - f_i`` of Eq. 10 as ``sigma_p'' = a + a_d`` (``a = u`` without lag,
``a' = (u - a) / T`` with it), ``u = -(Pi kron F) sigma(t - tau)`` (Eq. 11 with an exact
observer, so that ``rho = sigma``). For a wind ``w(t)`` that carries the vehicle (inertial
``p' = v_a + w``, measured ``v = v_a + w``, the command acting on ``v_a``: the ideal plant's
gust model) the equivalent input is ``a_d = w'(t)``; for a disturbance on the velocity
derivative it is the disturbance itself. With zero initial state and history (the formation
assembled, no message before ``t = tau`` meaning a zero command, which is what a zero history
gives), per axis and in Laplace form

``Sigma_p(s) = (T s + 1) [s^2 (T s + 1) I + Pi (f_v s + f_p) e^{-s tau}]^{-1} A_d(s)``

(``T = 0`` without lag; the factor ``(T s + 1)`` becomes 1 when the disturbance adds to the
command before the lag, ``entry="command"``), and ``Sigma_v(s) = s Sigma_p(s)``. It is evaluated
on the FFT grid of the sampled input, zero-padded until the slowest mode has decayed by
``settle_fraction`` (the circular convolution then wraps nothing back), and transformed back:
a route independent of the time-stepping simulation. The discrete Fourier approximation of the
convolution is second-order accurate in the sample period for a continuous input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from wingman.controllers.stability import ClosedLoop, spectral_abscissa

FREQUENCY_CHUNK_ENTRIES = 2**20  # complex entries of Pi-sized matrices solved per FFT chunk


def decay_rate_per_s(loop: ClosedLoop, tau_s: float, degree: int = 32) -> float:
    """Predicted decay rate (1/s) of the delayed loop: the rightmost characteristic root.

    Parameters
    ----------
    loop : ClosedLoop
        The per-axis closed loop; its ``lag_s`` (0 or not) is included.
    tau_s : float
        Delay in s.
    degree : int, optional
        Chebyshev collocation degree.

    Returns
    -------
    float
        Spectral abscissa ``alpha``: errors decay as ``exp(alpha t)`` (negative: stable).
    """
    return spectral_abscissa(loop, tau_s, degree)


def one_minus_cosine_rate_mps2(
    t_s: np.ndarray | float, amplitude_mps: float, start_s: float, duration_s: float
) -> np.ndarray:
    """Time derivative of the 1-cosine gust of Sec. 5.3, ``w(t) = (A/2)(1 - cos(2 pi s / T))``.

    ``w'(t) = (A/2) (2 pi / T) sin(2 pi (t - t_g) / T)`` for ``t_g < t < t_g + T``, else 0: the
    acceleration equivalent of a wind that carries the vehicle.

    Parameters
    ----------
    t_s : float or numpy.ndarray
        Time(s) in s.
    amplitude_mps : float
        Peak wind ``A`` in m/s.
    start_s, duration_s : float
        Gust start ``t_g`` and length ``T`` in s.

    Returns
    -------
    numpy.ndarray
        ``w'(t)`` in m/s^2, same shape as ``t_s``.
    """
    s = np.asarray(t_s, dtype=float) - start_s
    active = (s > 0) & (s < duration_s)
    omega = 2 * np.pi / duration_s
    return np.where(active, 0.5 * amplitude_mps * omega * np.sin(omega * s), 0.0)


@dataclass(frozen=True)
class DisturbanceResponse:
    """Predicted formation-error response of the delayed loop (:func:`disturbance_response`).

    Attributes
    ----------
    t_s : numpy.ndarray
        ``(K,)`` time in s (the input's grid).
    sigma : numpy.ndarray
        ``(K, N, 6)`` predicted ``sigma_i`` per follower: position (m) then velocity (m/s) errors
        per axis, the layout of :class:`validation.loop.simulate.Run`.
    position_error_m : numpy.ndarray
        ``(K,)`` ``max_i ||sigma_i,p||``.
    peak_position_error_m, peak_time_s : float
        Its maximum and when it occurs.
    padded_s : float
        Length of the zero-padded FFT window in s.
    """

    t_s: np.ndarray
    sigma: np.ndarray
    position_error_m: np.ndarray
    peak_position_error_m: float
    peak_time_s: float
    padded_s: float


def disturbance_response(
    loop: ClosedLoop,
    tau_s: float,
    t_s: np.ndarray,
    accel_mps2: np.ndarray,
    entry: Literal["acceleration", "command"] = "acceleration",
    settle_fraction: float = 1e-9,
) -> DisturbanceResponse:
    """Formation error of the delayed loop driven by an acceleration disturbance (frequency domain).

    Parameters
    ----------
    loop : ClosedLoop
        The per-axis closed loop (``Pi``, ``f_p``, ``f_v``, lag).
    tau_s : float
        Communication delay in s.
    t_s : numpy.ndarray
        ``(K,)`` uniform time grid; the loop is at rest before ``t_s[0]`` and the input is zero
        outside the grid.
    accel_mps2 : numpy.ndarray
        ``(K, N, 3)`` disturbance per follower and axis, or ``(K, 3)`` for all followers alike
        (for a carrying wind: its time derivative, e.g. :func:`one_minus_cosine_rate_mps2`).
    entry : {"acceleration", "command"}, optional
        Where the disturbance acts: on the vehicle's acceleration (after the lag), or added to
        the command (before it). The same without lag.
    settle_fraction : float, optional
        Zero padding lasts until the slowest mode has decayed by this factor.

    Returns
    -------
    DisturbanceResponse
        The predicted ``sigma`` on ``t_s`` and the peak of ``max_i ||sigma_i,p||``.

    Raises
    ------
    ValueError
        On a non-uniform grid, a shape mismatch, or an unstable loop (no steady response).
    """
    t = np.asarray(t_s, dtype=float)
    n = loop.n_followers
    a = np.asarray(accel_mps2, dtype=float)
    if a.ndim == 2:
        a = np.broadcast_to(a[:, None, :], (a.shape[0], n, a.shape[1]))
    if t.ndim != 1 or len(t) < 2 or a.shape != (len(t), n, 3):
        raise ValueError(f"need t_s (K,) and accel_mps2 (K, {n}, 3), got {t.shape}, {a.shape}")
    dt = (t[-1] - t[0]) / (len(t) - 1)
    if not np.allclose(np.diff(t), dt, rtol=1e-9, atol=0.0):
        raise ValueError("t_s must be a uniform grid")
    if entry not in ("acceleration", "command"):
        raise ValueError(f"entry must be 'acceleration' or 'command', got {entry!r}")
    alpha = spectral_abscissa(loop, tau_s)
    if alpha >= 0:
        raise ValueError(f"the delayed loop is not stable at tau = {tau_s} s (abscissa {alpha})")
    tail = math.log(1.0 / settle_fraction) / -alpha
    length = 1 << math.ceil(math.log2(len(t) + math.ceil(tail / dt)))
    s = 2j * np.pi * np.fft.rfftfreq(length, dt)
    spectrum = np.fft.rfft(a, n=length, axis=0)  # (F, N, 3)
    lag, fp, fv = loop.lag_s, loop.position_gain, loop.velocity_gain
    pos = np.empty_like(spectrum)
    chunk = max(1, FREQUENCY_CHUNK_ENTRIES // (n * n))
    eye = np.eye(n)
    for lo in range(0, len(s), chunk):
        sk = s[lo : lo + chunk]
        den = (sk**2 * (lag * sk + 1))[:, None, None] * eye + loop.pi[None] * (
            (fv * sk + fp) * np.exp(-sk * tau_s)
        )[:, None, None]
        num = (lag * sk + 1) if entry == "acceleration" else np.ones_like(sk)
        pos[lo : lo + chunk] = num[:, None, None] * np.linalg.solve(den, spectrum[lo : lo + chunk])
    k = len(t)
    sigma = np.empty((k, n, 6))
    sigma[..., :3] = np.fft.irfft(pos, n=length, axis=0)[:k]
    sigma[..., 3:] = np.fft.irfft(s[:, None, None] * pos, n=length, axis=0)[:k]
    err = np.linalg.norm(sigma[..., :3], axis=-1).max(axis=1)
    i = int(np.argmax(err))
    return DisturbanceResponse(t, sigma, err, float(err[i]), float(t[i]), length * dt)
