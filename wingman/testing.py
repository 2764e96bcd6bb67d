"""Formation bounds in a researcher's own test suite (pytest or any other).

The metrics are those of ``wingman check`` (:func:`wingman.validation.studies.check.case_metrics`):
``status_ok``, ``held`` (1 when the held criterion holds), ``iae.x`` ... ``itae.z`` (m s,
m s^2), ``final_error_m``, ``max_error_m``, ``late_max_error_m``, ``min_separation_m``,
``settling_time_s``, and on request the costly ``margin.AXIS`` and
``observed_delay_margin_s``; computed on one run of a scenario with the user's overrides, a
law among them::

    from wingman.testing import assert_bounds

    def test_my_law_keeps_the_formation():
        assert_bounds(
            "small-signal",
            {"status_ok": (1, None), "late_max_error_m": (None, 1.1)},
            overrides={"controller.law": "mylaw:factory"},
        )

A bound is ``(min, max)``, either side None. The run is deterministic, as in ``wingman check``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

Bounds = Mapping[str, tuple[float | None, float | None]]


def formation_metrics(
    scenario: str,
    metrics: set[str] | frozenset[str] = frozenset(),
    plant: str = "ideal",
    aircraft: str = "c172p",
    overrides: Mapping[str, Any] | None = None,
) -> dict[str, float]:
    """The check metrics of one run of ``scenario`` on ``plant`` (ideal, jsbsim or pointmass).

    ``metrics`` names the costly ones to compute as well (``margin.AXIS``,
    ``observed_delay_margin_s``, the certified margins of the ideal model); ``overrides`` are
    ``--set`` keys (``{"controller.law": "mylaw:factory"}``); ``aircraft`` is a built-in name or
    an aircraft file, ignored on the ideal model.
    """
    from wingman.validation.loop.scenario import merge_overrides
    from wingman.validation.studies.check import run_case

    merged = merge_overrides(list((overrides or {}).items()), "overrides")
    case = (scenario, plant, "" if plant == "ideal" else aircraft)
    return run_case(case, merged, {}, set(metrics))[1]


def assert_bounds(
    scenario: str,
    bounds: Bounds,
    plant: str = "ideal",
    aircraft: str = "c172p",
    overrides: Mapping[str, Any] | None = None,
) -> dict[str, float]:
    """Fly ``scenario`` once and assert every ``metric: (min, max)`` of ``bounds``.

    Returns the metrics. Raises AssertionError naming every bound that fails (value, bound),
    and KeyError for a metric the run does not have (naming those it has).
    """
    values = formation_metrics(scenario, set(bounds), plant, aircraft, overrides)
    unknown = sorted(set(bounds) - set(values))
    if unknown:
        raise KeyError(f"unknown metric(s) {', '.join(unknown)} (known: {', '.join(values)})")
    failed = []
    for metric, (low, high) in bounds.items():
        v = values[metric]
        v = float("inf") if v is None else float(v)
        if math.isnan(v) or (low is not None and v < low) or (high is not None and v > high):
            failed.append(f"{metric} = {v:.6g}, bound [{low}, {high}]")
    if failed:
        where = f"{scenario} on {plant}" + ("" if plant == "ideal" else f" ({aircraft})")
        raise AssertionError(f"{where}: " + "; ".join(failed))
    return values
