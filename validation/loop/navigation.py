"""Navigation errors: what each follower knows of its own state, GNSS-like and seeded.

The paper's law and observer use each follower's exact own state. A real follower knows its
position and velocity from its navigation system: the truth plus a bias constant over a run
(drawn once per follower and run, 1-sigma ``*_bias_*``) plus noise, a first-order Gauss-Markov
process with correlation time ``T`` and stationary 1-sigma ``*_noise_*`` (white when ``T = 0``):
``n_{k+1} = phi n_k + sqrt(1 - phi^2) sigma w_k`` with ``phi = exp(-dt / T)``.

The erroneous state is what follower ``i`` uses in its formation error (Eq. 9) and what it sends
to its neighbours; the plant, the inner loops and every metric use the true state. On the ideal
model a constant bias ``b = (b_p, b_v)`` moves the equilibrium of Eq. 11, ``Pi (f_p (rho_p + b_p)
+ f_v b_v) = 0`` with ``rho_v = 0``, to ``rho_p = -b_p - (f_v / f_p) b_v`` for every follower.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from wingman.validation.loop.scenario import NavigationSpec

NAV_STREAM = 0x6E6176  # entropy word of the navigation draws ("nav"), apart from other streams


class NavigationErrors:
    """Bias and Gauss-Markov noise of each run's followers, advanced once per control step.

    Parameters
    ----------
    spec : NavigationSpec
        1-sigma values per ENU axis and the correlation time.
    n_followers : int
        Followers per run.
    dt_s : float
        Control period in s.
    seeds : list of int
        One seed per run (the scenario's seed stream).
    """

    def __init__(
        self, spec: NavigationSpec, n_followers: int, dt_s: float, seeds: list[int]
    ) -> None:
        self._rngs = [np.random.default_rng([NAV_STREAM, s]) for s in seeds]
        shape = (n_followers, 6)
        bias_sigma = np.array([*spec.position_bias_m, *spec.velocity_bias_mps])
        self._sigma = np.array([*spec.position_noise_m, *spec.velocity_noise_mps])
        self.bias = np.stack([rng.standard_normal(shape) * bias_sigma for rng in self._rngs])
        self._noise = np.stack([rng.standard_normal(shape) * self._sigma for rng in self._rngs])
        self._phi = float(np.exp(-dt_s / spec.correlation_s)) if spec.correlation_s > 0 else 0.0

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The followers' states ``(R, N, 6)`` as they know them; then advance the noise."""
        known = x + self.bias + self._noise
        w = np.stack([rng.standard_normal(self._noise.shape[1:]) for rng in self._rngs])
        self._noise = self._phi * self._noise + np.sqrt(1 - self._phi**2) * self._sigma * w
        return known
