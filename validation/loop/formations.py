"""Formations of any size: a shape, a spacing, a graph and one gain make a scenario's tables.

``formation.shape`` (``line``, ``vee``, ``echelon``, ``grid``) with ``formation.count`` followers
``formation.spacing_m`` apart generates Table 2-like offsets in the leader's track frame
(behind, to the left), and initial positions that many metres off them
(``formation.initial_error_m``, a seeded uniform draw per axis). ``topology.graph`` (``chain``,
``ring``, ``k_nearest`` with ``topology.k``, ``complete``) generates Lambda: the follower nearest
the leader hears the leader (a Lambda link from it, counted as pinning, as the paper's UAV3);
``controller.gain`` sets every ``K_i``. The generated keys (offsets, initial positions,
adjacency, pinning, any switching schedule, feedback gains) replace those of the scenario and
of its base, an ``adjacency`` written beside ``shape`` included; so ``--set formation.count=16``
and Monte Carlo over ``formation.count`` resize any scenario that has (or is given) a shape.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

SHAPES = ("line", "vee", "echelon", "grid")
GRAPHS = ("chain", "ring", "k_nearest", "complete")
FORMATION_KEYS = {"shape", "count", "spacing_m", "initial_error_m"}
MAX_COUNT = 256
MAX_GENERATED = 1e4  # the largest spacing (m), initial error (m) and gain
# The generator's keys beside each section's own, as the scenario schema states them
# (validation.loop.schema); expand() checks the same values.
GENERATOR_SCHEMA = {
    "formation": {
        "shape": {"enum": list(SHAPES)},
        "count": {"type": "integer", "minimum": 1, "maximum": MAX_COUNT, "default": 4},
        "spacing_m": {"type": "number", "exclusiveMinimum": 0, "maximum": MAX_GENERATED,
                      "default": 60.0},
        "initial_error_m": {"type": "number", "minimum": 0, "maximum": MAX_GENERATED,
                            "default": 20.0},
    },
    "topology": {
        "graph": {"enum": list(GRAPHS), "default": "chain"},
        "k": {"type": "integer", "minimum": 1, "default": 2},
    },
    "controller": {"gain": {"type": "number", "exclusiveMinimum": 0, "maximum": MAX_GENERATED,
                            "default": 5.5}},
}  # fmt: skip


def _slots(shape: str, count: int) -> np.ndarray:
    """``(count, 2)`` positions in spacings: (behind the leader, to its left)."""
    out = []
    if shape == "line":  # abreast, alternating right and left
        out = [(0.0, (k // 2 + 1) * (1 if k % 2 else -1)) for k in range(count)]
    elif shape == "vee":
        out = [(k // 2 + 1, (k // 2 + 1) * (1 if k % 2 else -1)) for k in range(count)]
    elif shape == "echelon":  # to the right, one step back and out each
        out = [(k + 1, -(k + 1)) for k in range(count)]
    else:  # grid: rows behind the leader, the leader at the front of the middle column
        cols = max(1, math.ceil(math.sqrt(count + 1)))
        cols += 1 - cols % 2  # odd, so that the leader heads the middle column
        cells = [(r, c - (cols - 1) / 2) for r in range(count + 1) for c in range(cols)]
        out = [c for c in cells if c != (0, 0.0)][:count]
    return np.array(out, dtype=float)


def _adjacency(graph: str, k: int, offsets: np.ndarray) -> np.ndarray:
    """Lambda (leader first) for followers at ``offsets (N, 3)``: nearest follower pinned."""
    n = len(offsets)
    adj = np.zeros((n + 1, n + 1))
    order = np.argsort(np.linalg.norm(offsets, axis=1), kind="stable")
    adj[1 + order[0], 0] = 1.0
    if graph in ("chain", "ring"):
        for a, b in itertools.pairwise(order):
            adj[1 + b, 1 + a] = 1.0
        if graph == "ring" and n > 2:
            adj[1 + order[0], 1 + order[-1]] = 1.0
    elif graph == "complete":
        adj[1:, 1:] = 1.0 - np.eye(n)
    else:
        dist = np.linalg.norm(offsets[:, None] - offsets[None], axis=-1) + np.diag([np.inf] * n)
        for i in range(n):
            for j in np.argsort(dist[i], kind="stable")[:k]:
                adj[1 + i, 1 + j] = 1.0
    return adj


def expand(table: dict[str, Any], fail) -> dict[str, Any]:
    """Replace a generated formation's keys in a merged scenario table; ``fail(msg)`` raises.

    Tables without ``formation.shape`` pass unchanged.
    """
    form = table.get("formation", {})
    if not isinstance(form, dict) or "shape" not in form:
        return table
    keys = {k: form.pop(k) for k in list(form) if k in FORMATION_KEYS}
    shape, count = keys.get("shape"), keys.get("count", 4)
    spacing, error = keys.get("spacing_m", 60.0), keys.get("initial_error_m", 20.0)
    topo, ctrl = table.setdefault("topology", {}), table.setdefault("controller", {})
    graph, k = topo.pop("graph", "chain"), topo.pop("k", 2)
    gain = ctrl.pop("gain", 5.5)
    if shape not in SHAPES:
        fail(f"formation.shape must be one of {', '.join(SHAPES)}, got {shape!r}")
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_COUNT:
        fail(f"formation.count must be an integer in [1, {MAX_COUNT}], got {count!r}")
    for name, value, hi in (
        ("formation.spacing_m", spacing, MAX_GENERATED),
        ("formation.initial_error_m", error, MAX_GENERATED),
        ("controller.gain", gain, MAX_GENERATED),
    ):
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not (0 < value <= hi if name != "formation.initial_error_m" else 0 <= value <= hi)
        ):
            fail(f"{name} must be a number in {'[0' if 'error' in name else '(0'}, {hi:g}]")
    if graph not in GRAPHS:
        fail(f"topology.graph must be one of {', '.join(GRAPHS)}, got {graph!r}")
    if graph == "k_nearest" and (
        isinstance(k, bool) or not isinstance(k, int) or not 1 <= k < max(2, count)
    ):
        fail(f"topology.k must be an integer in [1, {max(1, count - 1)}], got {k!r}")
    leader = table.get("leader", {})
    v = np.array(leader.get("velocity_mps", [50.0, 0.0, 0.0]), dtype=float)[:2]
    track = v / np.linalg.norm(v) if np.linalg.norm(v) > 0 else np.array([1.0, 0.0])
    left = np.array([-track[1], track[0]])
    slots = _slots(shape, count) * spacing
    offsets = np.zeros((count, 3))
    offsets[:, :2] = -slots[:, :1] * track + slots[:, 1:] * left
    seed = table.get("simulation", {}).get("seed", 0)
    rng = np.random.default_rng(np.random.SeedSequence(int(seed)).spawn(4)[3])
    start = np.array(leader.get("position_m", [0.0, 0.0, 3000.0]), dtype=float)
    initial = start + offsets + rng.uniform(-error, error, offsets.shape)
    form.update(offsets_m=offsets.round(6).tolist(), initial_position_m=initial.round(6).tolist())
    form.pop("initial_velocity_mps", None)
    topo.update(adjacency=_adjacency(graph, k, offsets).tolist(), pinning=[0.0] * count)
    topo.pop("schedule", None)
    ctrl["feedback_gains"] = [float(gain)] * count
    delay = table.get("delay", {})
    extra = delay.get("link_extra_s") if isinstance(delay, dict) else None
    if extra is not None and len(extra) != count:  # a base's per-link delays of another size
        delay.pop("link_extra_s")
    return table
