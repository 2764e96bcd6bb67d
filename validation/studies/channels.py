"""A linear theory of the aircraft that is identified, not assumed: each inner-loop channel.

The first-order lag of the fidelity ladder is one number per airframe; the measured step
responses of its acceleration channels (along track, lateral, vertical) overshoot and start
late. Each channel is identified here from a closed-inner-loop acceleration step in JSBSim
(:func:`wingman.aircraft.identify.acceleration_step`) as a second-order response with dead
time, ``G(s) = K w^2 e^{-s L} / (s^2 + 2 zeta w s + w^2)``, at two step sizes (the
response's dependence on amplitude is the first thing a linear model cannot carry). The
exact delay margin of Eq. 13 with those channels in the loop is then, per mode ``lambda`` of
Pi and per channel, the smallest ``tau`` at which ``1 + lambda C(s) G(s) e^{-s tau} / s^2``
has a root on the imaginary axis, ``C(s) = f_p + f_v s``: the stability boundary a linear
theory of this airframe predicts.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.optimize import brentq, least_squares

CHANNELS = ("along-track", "lateral", "vertical")  # ENU east, north, up when flying east
AMPLITUDES = (0.5, 1.0)  # the identification step x these


def second_order_step(t_s: np.ndarray, gain: float, w: float, zeta: float, dead_s: float):
    """Step response of ``K w^2 e^{-s L} / (s^2 + 2 zeta w s + w^2)`` (any damping)."""
    tau = np.maximum(np.asarray(t_s, float) - dead_s, 0.0)
    if zeta < 1.0 - 1e-9:
        wd = w * math.sqrt(1 - zeta**2)
        y = 1 - np.exp(-zeta * w * tau) * (
            np.cos(wd * tau) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * tau)
        )
    elif zeta > 1.0 + 1e-9:
        r = math.sqrt(zeta**2 - 1)
        p1, p2 = w * (zeta - r), w * (zeta + r)
        y = 1 - (p2 * np.exp(-p1 * tau) - p1 * np.exp(-p2 * tau)) / (p2 - p1)
    else:
        y = 1 - (1 + w * tau) * np.exp(-w * tau)
    return gain * y


def fit_channel(t_s: np.ndarray, achieved: np.ndarray, step: float) -> dict[str, float]:
    """Least-squares fit of :func:`second_order_step` to a measured response to ``step``.

    Returns ``gain`` (achieved over commanded at steady state), ``w_rad_s``, ``zeta``,
    ``dead_s``, the 63 % rise ``rise_s``, the overshoot, the fit's rms residual relative to
    the step and ``fitted_s`` (the span fitted).
    """
    y = np.asarray(achieved, float) / step
    # a protection that engages (a climb that reaches its limit) ends the linear response:
    # fit up to where the response falls back below 60 % of its peak
    peak = int(np.argmax(y))
    fall = np.flatnonzero(y[peak:] < 0.6 * y[peak])
    if fall.size:
        t_s, y = t_s[: peak + fall[0]], y[: peak + fall[0]]

    def resid(p):
        return second_order_step(t_s, p[0], p[1], p[2], p[3]) - y

    best = None
    for w0 in (1.0, 3.0, 8.0):
        for z0 in (0.4, 0.8):
            res = least_squares(
                resid,
                x0=(max(y[-20:].mean(), 0.1), w0, z0, 0.1),
                bounds=((0.01, 0.05, 0.05, 0.0), (5.0, 50.0, 5.0, 3.0)),
            )
            if best is None or res.cost < best.cost:
                best = res
    gain, w, zeta, dead = (float(v) for v in best.x)
    hit = np.flatnonzero(y >= 0.63 * gain)
    return {
        "gain": gain,
        "w_rad_s": w,
        "zeta": zeta,
        "dead_s": dead,
        "rise_s": float(t_s[hit[0]]) if hit.size else math.inf,
        "overshoot": float(max(0.0, y.max() / gain - 1.0)),
        "rms_residual": float(np.sqrt(np.mean(resid(best.x) ** 2))),
        "fitted_s": float(t_s[-1]),
    }


def channel_response(ch: dict[str, float], omega_rad_s: np.ndarray) -> np.ndarray:
    """``G(j omega)`` of an identified channel."""
    s = 1j * np.asarray(omega_rad_s, float)
    w, z = ch["w_rad_s"], ch["zeta"]
    return ch["gain"] * w**2 * np.exp(-s * ch["dead_s"]) / (s**2 + 2 * z * w * s + w**2)


def mode_margin_with_channel(
    lam: float, position_gain: float, velocity_gain: float, ch: dict[str, float]
) -> tuple[float, float]:
    """Smallest delay at which mode ``lam`` of Eq. 13 with channel ``ch`` crosses: ``(tau, w)``.

    The open loop ``H(j w) = lam (f_p + f_v j w) G(j w) / (j w)^2`` crosses ``|H| = 1`` at one
    or more frequencies; at each the delay that closes the phase to -pi is
    ``(pi + arg H) / w`` (mod ``2 pi / w``); the margin is the smallest (``inf`` if ``|H|``
    never reaches 1, 0 if the undelayed loop has no phase margin).
    """

    def h(w):
        w = np.asarray(w, float)
        return (
            lam * (position_gain + velocity_gain * 1j * w) * channel_response(ch, w) / (1j * w) ** 2
        )

    grid = np.geomspace(1e-3, 50.0, 20000)
    mag = np.abs(h(grid)) - 1.0
    best = (math.inf, math.nan)
    for k in np.flatnonzero(np.sign(mag[:-1]) != np.sign(mag[1:])):
        w = brentq(lambda x: abs(h(x)) - 1.0, grid[k], grid[k + 1])
        phase = float(np.angle(h(w)))
        tau = ((math.pi + phase) % (2 * math.pi)) / w
        if tau < best[0]:
            best = (tau, w)
    return best


def channel_margin(
    pi: np.ndarray, position_gain: float, velocity_gain: float, channels: dict[str, dict]
) -> dict[str, Any]:
    """The exact delay margin of Eq. 13 with identified channels: the worst mode and channel."""
    out = {"margin_s": math.inf, "channel": None, "mode": None, "crossing_rad_s": None}
    for lam in np.real(np.linalg.eigvals(pi)):
        for name, ch in channels.items():
            tau, w = mode_margin_with_channel(float(lam), position_gain, velocity_gain, ch)
            if tau < out["margin_s"]:
                out = {"margin_s": tau, "channel": name, "mode": float(lam), "crossing_rad_s": w}
    return out


def identify_channels(config, seconds: float = 6.0) -> dict[str, Any]:
    """Each channel of an airframe fitted at :data:`AMPLITUDES` x its identification step.

    Over ``seconds`` (6 s, as the identification: a longer vertical step reaches the climb
    protection, which ends the linear response).
    """
    from wingman.aircraft.identify import acceleration_step, step_size_mps2

    out: dict[str, Any] = {}
    for axis, name in enumerate(CHANNELS):
        fits = {}
        for k in AMPLITUDES:
            step = k * step_size_mps2(config, axis)
            t, a = acceleration_step(config, axis, step, seconds)
            fits[f"{k:g}"] = {**fit_channel(t, a, step), "step_mps2": step}
        out[name] = fits
    return out
