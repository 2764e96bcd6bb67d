"""When a 1-cosine gust reaches each aircraft: all at once, or as a front moving through them.

A gust that crosses a formation does not hit every aircraft at the same instant: modelled as a
front (a plane normal to the gust's direction) moving along that direction at
``front_speed_mps`` and reaching the leader's reference position at ``start_s``, each aircraft
is hit at the first control step at which the front has reached its position. With speed 0
every gusted aircraft is hit at ``start_s`` (the paper's case). Every plant uses this rule.

The direction and the leader's reference position may be given per aircraft (``(M, 3)``): a
batch of runs flattened to ``M = R x (N + 1)`` aircraft, each run with its own gust.
"""

from __future__ import annotations

import numpy as np


class GustFront:
    """Per-aircraft start times of a gust.

    Parameters
    ----------
    peak_enu_mps : numpy.ndarray
        ``(3,)`` peak gust vector, or ``(M, 3)`` one per aircraft; its direction is the front's.
    start_s : float
        When the front passes the leader's starting point (or hits everyone, at speed 0).
    front_speed_mps : float
        Speed of the front along the gust's direction; 0 for all at once.
    leader_at_start_m : numpy.ndarray
        ``(3,)`` or ``(M, 3)``: where the leader's reference (of each aircraft's run) is at
        ``start_s`` (ENU): the front is there then.
    gusted : numpy.ndarray
        ``(M,)`` bool, which aircraft the gust acts on (leader first).
    """

    def __init__(
        self,
        peak_enu_mps: np.ndarray,
        start_s: float,
        front_speed_mps: float,
        leader_at_start_m: np.ndarray,
        gusted: np.ndarray,
    ) -> None:
        peak = np.asarray(peak_enu_mps, float)
        norm = np.linalg.norm(peak, axis=-1, keepdims=True)
        self.unit = np.divide(peak, norm, out=np.zeros_like(peak), where=norm > 0)
        self._start, self._speed = start_s, front_speed_mps
        self._ref = np.asarray(leader_at_start_m, float)
        self._gusted = np.asarray(gusted, bool)
        self.start_s = np.full(len(self._gusted), np.nan)

    def update(self, t_s: float, positions_m: np.ndarray) -> np.ndarray:
        """Mark the aircraft (positions ``(M, 3)``) that the gust reaches at ``t_s``.

        Returns
        -------
        numpy.ndarray
            ``(M,)`` bool, the aircraft hit at this step.
        """
        waiting = self._gusted & np.isnan(self.start_s)
        if self._speed == 0:
            reached = waiting & (t_s >= self._start - 1e-9)
        else:
            rel = np.asarray(positions_m) - self._ref
            unit = self.unit
            ahead = rel @ unit if unit.ndim == 1 else np.einsum("mi,mi->m", rel, unit)
            reached = waiting & (ahead <= self._speed * (t_s - self._start) + 1e-9)
        self.start_s[reached] = t_s
        return reached
