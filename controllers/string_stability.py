"""String stability of Eq. 11 on its graph: how much each hop amplifies the error ahead of it.

None of the paper's results bounds the transient a follower passes on. Per axis, Eq. 13 reads
in Laplace ``s^2 (T s + 1) e_i = -C(s) e^{-s tau} sum_j Pi_ij e_j`` with ``C(s) = f_p + f_v s``
(the inner-loop lag ``T`` is 0 on the paper's double integrator), so the error of receiver
``i`` answers the error of each sender ``j`` it hears through

``G_ij(s) = -Pi_ij C(s) e^{-s tau} / (s^2 (T s + 1) + Pi_ii C(s) e^{-s tau})``.

The hop is *string stable* at ``tau`` when its own loop is stable (the denominator's roots in
the left half plane: ``tau`` below the exact margin of the scalar mode ``Pi_ii``) and its peak
gain ``||G_ij||_inf <= 1``; the graph is when every hop is. Along a chain the transfer from the
first follower's error to the last one's is the product of its hops (each follower hears only
the one ahead), whose peak bounds the L2 amplification of any transient.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar
from wingman.controllers.stability import ClosedLoop, mode_margin

OMEGA_RAD_S = np.geomspace(1e-3, 20.0, 4000)  # the grid the peak is searched on, then refined


def hop_transfer(loop: ClosedLoop, i: int, j: int, tau_s: float, s) -> np.ndarray:
    """``G_ij(s)`` of the hop from sender ``j`` to receiver ``i`` at complex ``s`` (array)."""
    s = np.asarray(s, complex)
    c = (loop.position_gain + loop.velocity_gain * s) * np.exp(-s * tau_s)
    den = s**2 * (loop.lag_s * s + 1) + loop.pi[i, i] * c
    return -loop.pi[i, j] * c / den


def hop_response(loop: ClosedLoop, i: int, j: int, tau_s: float, omega_rad_s) -> np.ndarray:
    """``G_ij(j omega)`` of the hop from sender ``j`` to receiver ``i`` (complex array)."""
    return hop_transfer(loop, i, j, tau_s, 1j * np.asarray(omega_rad_s, float))


def _peak(response) -> tuple[float, float]:
    """Peak of ``|response(omega)|`` over :data:`OMEGA_RAD_S`, refined: ``(gain, omega)``."""
    mags = np.abs(response(OMEGA_RAD_S))
    k = int(np.argmax(mags))
    lo, hi = OMEGA_RAD_S[max(k - 1, 0)], OMEGA_RAD_S[min(k + 1, OMEGA_RAD_S.size - 1)]
    if hi > lo:
        res = minimize_scalar(
            lambda w: -abs(response(np.array([w]))[0]),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-9},
        )
        if -res.fun > mags[k]:
            return float(-res.fun), float(res.x)
    return float(mags[k]), float(OMEGA_RAD_S[k])


@dataclass(frozen=True)
class Hop:
    """One hop of the graph at one delay: its peak gain, where, and whether its loop is stable."""

    receiver: int
    sender: int
    peak_gain: float
    peak_rad_s: float
    stable: bool

    @property
    def string_stable(self) -> bool:
        """Stable and not amplifying (peak gain at most 1)."""
        return self.stable and self.peak_gain <= 1.0


def hops(loop: ClosedLoop, tau_s: float) -> list[Hop]:
    """Every hop ``j -> i`` of the followers' graph (``Pi_ij != 0``, ``i != j``) at ``tau_s``.

    Hops with the same ``(Pi_ii, Pi_ij)`` have the same response: each is computed once.
    """
    out, seen = [], {}
    n = loop.n_followers
    for i in range(n):
        for j in range(n):
            if i == j or loop.pi[i, j] == 0:
                continue
            key = (float(loop.pi[i, i]), float(loop.pi[i, j]))
            if key not in seen:
                margin = mode_margin(
                    complex(key[0]), loop.position_gain, loop.velocity_gain, loop.lag_s
                ).delay_margin_s
                gain, w = _peak(lambda om, i=i, j=j: hop_response(loop, i, j, tau_s, om))
                seen[key] = (gain, w, tau_s < margin)
            out.append(Hop(i, j, *seen[key]))
    return out


def chain_path(loop: ClosedLoop) -> list[int] | None:
    """The followers in order along a chain (each hears exactly the one ahead), or None."""
    n = loop.n_followers
    senders = {i: [j for j in range(n) if j != i and loop.pi[i, j] != 0] for i in range(n)}
    heads = [i for i in range(n) if not senders[i]]
    if len(heads) != 1 or any(len(v) > 1 for v in senders.values()):
        return None
    path, nxt = [heads[0]], {v[0]: i for i, v in senders.items() if v}
    while path[-1] in nxt:
        path.append(nxt[path[-1]])
    return path if len(path) == n else None


def cascade_peak(loop: ClosedLoop, tau_s: float, path: list[int]) -> tuple[float, float]:
    """Peak gain of the transfer from the first to the last follower of a chain ``path``."""

    def response(om):
        out = np.ones_like(np.asarray(om, float), dtype=complex)
        for a, b in itertools.pairwise(path):
            out = out * hop_response(loop, b, a, tau_s, om)
        return out

    return _peak(response)


def string_stability(
    loop: ClosedLoop, tau_hi_s: float, tol_s: float = 1e-3, scan: int = 16
) -> dict:
    """The largest delay at which every hop is string stable, and the worst hop at ``tau``.

    The delay is scanned over ``[0, tau_hi_s]`` at ``scan`` points and the first loss is
    bisected to ``tol_s`` (a second crossing beyond it is reported as ``monotone: False``).

    Returns
    -------
    dict
        ``margin_s`` (None: no hop at all; ``tau_hi_s`` when string stable over the range),
        ``bracket``, ``monotone``, ``peak_gain_at`` (``{tau: worst peak}`` on the scan) and
        ``hops`` (count).
    """

    def worst(tau: float) -> tuple[bool, float]:
        hs = hops(loop, tau)
        return all(h.string_stable for h in hs), max((h.peak_gain for h in hs), default=0.0)

    if not hops(loop, 0.0):
        return {"margin_s": None, "bracket": None, "monotone": True, "peak_gain_at": {}, "hops": 0}
    taus = np.linspace(0.0, tau_hi_s, scan)
    reads = [worst(float(t)) for t in taus]
    ok = [r[0] for r in reads]
    changes = sum(a != b for a, b in itertools.pairwise(ok))
    out = {
        "peak_gain_at": {f"{t:.4g}": r[1] for t, r in zip(taus, reads, strict=True)},
        "hops": len(hops(loop, 0.0)),
        "monotone": changes <= 1 and ok[0],
    }
    if not ok[0]:
        return {**out, "margin_s": 0.0, "bracket": None}
    first = next((k for k in range(1, len(ok)) if not ok[k]), None)
    if first is None:
        return {**out, "margin_s": float(tau_hi_s), "bracket": None}
    lo, hi = float(taus[first - 1]), float(taus[first])
    while hi - lo > tol_s:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if worst(mid)[0] else (lo, mid)
    return {**out, "margin_s": lo, "bracket": [lo, hi]}


def chain_amplification(errors_m: np.ndarray, path: list[int], dt_s: float) -> float:
    """Measured L2 amplification of a transient along a chain: ``||e_last|| / ||e_first||``.

    ``errors_m`` is ``(K, N, 3)`` position errors; the L2 norm is over time and axes.
    """
    first, last = errors_m[:, path[0], :], errors_m[:, path[-1], :]
    num = math.sqrt(float(np.sum(last**2)) * dt_s)
    den = math.sqrt(float(np.sum(first**2)) * dt_s)
    return num / den if den > 0 else math.inf


def string_result(loop: ClosedLoop, tau_s: float, exact_margin_s: float) -> dict:
    """``wingman stability``'s string-stability entry: the margin, and every hop at ``tau_s``.

    On a chain, also the predicted peak amplification from the first follower to the last.
    """
    out = string_stability(loop, exact_margin_s) if exact_margin_s > 0 else {"margin_s": 0.0}
    at = hops(loop, tau_s)
    worst = max(at, key=lambda h: h.peak_gain, default=None)
    out.update(
        {
            "worst_hop_at_tau": None
            if worst is None
            else {
                "receiver": f"UAV{worst.receiver + 1}",
                "sender": f"UAV{worst.sender + 1}",
                "peak_gain": worst.peak_gain,
                "peak_rad_s": worst.peak_rad_s,
            },
            "string_stable_at_tau": all(h.string_stable for h in at),
        }
    )
    path = chain_path(loop)
    if path is not None and len(path) > 1:
        gain, w = cascade_peak(loop, tau_s, path)
        out["chain"] = {
            "path": [f"UAV{i + 1}" for i in path],
            "first_to_last_peak_gain_at_tau": gain,
            "peak_rad_s": w,
        }
    return out


def predicted_chain_response(
    loop: ClosedLoop, tau_s: float, path: list[int], first_m: np.ndarray, dt_s: float
) -> np.ndarray:
    """The last follower's error the linear model predicts from the first one's, ``(K, 3)``.

    ``first_m`` is the first follower's position error over time (``(K, 3)``, every ``dt_s``),
    filtered through the chain's cascade. The filtering is by FFT on ``s = sigma + j omega``
    (an exponential window, ``sigma`` = 24 over the padded span, so that the cascade's long,
    lightly damped ringing does not wrap around). A zero-order hold at ``dt_s`` adds half a
    sample of delay, so the cascade is taken at ``tau + dt / 2``.
    """
    k = first_m.shape[0]
    n = 4 * k
    sigma = 24.0 / (n * dt_s)
    t = np.arange(k) * dt_s
    s = sigma + 2j * np.pi * np.fft.rfftfreq(n, dt_s)
    h = np.ones_like(s)
    for a, b in itertools.pairwise(path):
        h = h * hop_transfer(loop, b, a, tau_s + 0.5 * dt_s, s)
    spectrum = np.fft.rfft(first_m * np.exp(-sigma * t)[:, None], n=n, axis=0)
    return np.fft.irfft(h[:, None] * spectrum, n=n, axis=0)[:k] * np.exp(sigma * t)[:, None]
