"""Batches of runs that differ per run: the points of a margin search flown in one loop.

The loop steps ``R`` runs together. Monte Carlo batches differ only in their seeds; a margin
search batches the points of its axis, runs that differ in the values the axes set: the fixed
delay, the gust's amplitude and direction, the followers' initial positions (:data:`VARIED`).
Everything else (the time grid, the graph, the gains, the criterion, the leader) is the
batch's, and :func:`check_batch` refuses a batch whose runs differ in anything else, naming
the key. The plants of a batch take the per-run values from :func:`followers_initial` and
:func:`gust_peaks_mps`, the delay lines from :func:`fixed_delays_s`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from wingman.validation.loop.scenario import Scenario

VARIED = {  # what the runs of one batch may differ in: section -> keys
    "delay": ("tau_s",),
    "gust": ("amplitude_mps", "direction", "vector_mps"),
    "formation": ("initial_position_m",),
}


def batchable(keys: Sequence[str]) -> bool:
    """Whether scenario overrides on ``keys`` (``delay.tau_s``, ...) leave runs batchable.

    ``delay.kind`` is allowed too: every point of a delay search sets it to the same value.
    """
    allowed = {f"{s}.{k}" for s, ks in VARIED.items() for k in ks} | {"delay.kind"}
    return all(k in allowed for k in keys)


def check_batch(runs: Sequence[Scenario]) -> None:
    """Refuse runs that differ in anything but :data:`VARIED` from the first.

    Raises
    ------
    ValueError
        Naming the first key in which a run differs (``delay.kind``, ...).
    """
    base = runs[0]
    for r, s in enumerate(runs[1:], 1):
        if s is base:
            continue
        for f in dataclasses.fields(Scenario):
            a, b = getattr(base, f.name), getattr(s, f.name)
            if a == b:
                continue
            if not dataclasses.is_dataclass(a):
                raise ValueError(_differs(r, f.name))
            skip = VARIED.get(f.name, ())
            for g in dataclasses.fields(a):
                if g.name not in skip and getattr(a, g.name) != getattr(b, g.name):
                    raise ValueError(_differs(r, f"{f.name}.{g.name}"))


def _differs(r: int, key: str) -> str:
    allowed = ", ".join(f"{s}.{k}" for s, keys in VARIED.items() for k in keys)
    return (
        f"run {r} of the batch differs from run 0 in {key} "
        f"(a batch's runs may differ only in {allowed})"
    )


def followers_initial(runs: Sequence[Scenario]) -> np.ndarray:
    """``(R, N, 6)`` the followers' initial states of every run."""
    return np.array([s.followers_initial() for s in runs])


def gust_peaks_mps(runs: Sequence[Scenario]) -> np.ndarray:
    """``(R, 3)`` each run's peak gust vector (ENU, m/s; zero: no gust)."""
    return np.array([s.gust.peak_vector_mps() for s in runs])


def fixed_delays_s(runs: Sequence[Scenario]) -> list[float]:
    """Each run's fixed delay ``delay.tau_s`` (s)."""
    return [s.delay.tau_s for s in runs]
