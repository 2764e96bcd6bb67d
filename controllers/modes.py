"""Which modes of Eq. 13 each follower's error carries, and their rightmost roots.

On a graph whose followers' links form no cycle (the paper's), ``Pi`` is triangular up to an
ordering: follower ``i``'s error is driven by its own mode ``Pi_ii`` and by the errors it
hears, so it carries its own mode and every mode upstream of it. Late in a run the slowest of
those dominates: the rightmost characteristic root among them is the rate (and frequency) a
fit of that follower's error measures. Comparing each follower with the mode it carries is
the like-with-like test of the decay rate; the loop's rightmost root is only the slowest
follower's.
"""

from __future__ import annotations

import numpy as np
from wingman.controllers.stability import ClosedLoop, delay_system_roots


def mode_root(lam: complex, loop: ClosedLoop, tau_s: float, degree: int = 32) -> complex:
    """The rightmost root of one scalar mode ``lambda`` of Eq. 13 at delay ``tau_s``.

    ``s^2 (T s + 1) + lambda (f_p + f_v s) e^{-s tau} = 0``, from the spectral discretisation
    of :func:`wingman.controllers.stability.delay_system_roots` on one follower's axis model.
    """
    a, b, f = loop.axis_model()
    n = lam * (b @ f)
    if abs(np.imag(lam)) > 0:
        raise ValueError("mode_root takes the real modes of a triangular Pi")
    roots = delay_system_roots(a, -np.real(n), tau_s, degree)
    return complex(roots[np.argmax(roots.real)])


def upstream(pi: np.ndarray) -> list[set[int]]:
    """Per follower, the followers whose errors reach it through the graph (itself included)."""
    n = pi.shape[0]
    hears = [{j for j in range(n) if j != i and pi[i, j] != 0} for i in range(n)]
    out = []
    for i in range(n):
        seen, todo = {i}, [i]
        while todo:
            for j in hears[todo.pop()]:
                if j not in seen:
                    seen.add(j)
                    todo.append(j)
        out.append(seen)
    return out


def follower_roots(loop: ClosedLoop, tau_s: float) -> list[dict]:
    """Per follower: the mode it carries that decays slowest and that mode's rightmost root.

    Returns
    -------
    list of dict
        ``follower`` (0-based), ``mode`` (the follower whose ``Pi_ii`` it is), ``lambda``,
        ``root`` (complex) and ``modes`` (every follower whose mode it carries).
    """
    roots = {i: mode_root(complex(loop.pi[i, i]), loop, tau_s) for i in range(loop.n_followers)}
    out = []
    for i, carried in enumerate(upstream(loop.pi)):
        slow = max(carried, key=lambda j: roots[j].real)
        out.append(
            {
                "follower": i,
                "mode": slow,
                "lambda": float(loop.pi[slow, slow]),
                "root": roots[slow],
                "modes": sorted(carried),
            }
        )
    return out


def fit_damped_cosine(
    t_s: np.ndarray, e_m: np.ndarray, guess: complex
) -> tuple[float, float] | None:
    """Least-squares fit of ``A e^{sigma t} cos(omega t + phi) + c`` to one error component.

    ``guess`` is a root ``sigma + j omega`` to start from. Returns ``(sigma, omega)`` (1/s,
    rad/s), or None when the fit does not converge.
    """
    from scipy.optimize import curve_fit

    t0 = float(t_s[0])

    def model(t, amp, sigma, omega, phi, c):
        return amp * np.exp(sigma * (t - t0)) * np.cos(omega * (t - t0) + phi) + c

    scale = float(np.max(np.abs(e_m))) or 1.0
    p0 = (scale, guess.real, max(abs(guess.imag), 1e-3), 0.0, 0.0)
    best = None
    for phi in np.linspace(-np.pi, np.pi, 8, endpoint=False):  # the phase has local minima
        try:
            p, _ = curve_fit(model, t_s, e_m, p0=(*p0[:3], phi, 0.0), maxfev=4000)
        except (RuntimeError, ValueError):
            continue
        cost = float(np.sum((model(t_s, *p) - e_m) ** 2))
        if best is None or cost < best[0]:
            best = (cost, p)
    if best is None:
        return None
    return float(best[1][1]), abs(float(best[1][2]))
