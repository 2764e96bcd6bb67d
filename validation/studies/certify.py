"""Stability guarantees of a scenario, side by side and checked against simulation.

Three numbers for the delay (``wingman stability``): the largest delay the Lyapunov-Krasovskii
LMI certifies, the delay the Eq. 26-27 norm bound allows, and the exact delay margin of the
linear loop (Eq. 13); the margin is confirmed by the spectral abscissa and by simulated growth
rates just below and just above it. See :mod:`controllers.stability` for the derivations.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from aircraft.config import AircraftConfig
from controllers.stability import (
    ClosedLoop,
    DelayLmi,
    exact_delay_margin,
    lmi_max_tau,
    norm_bound_max_tau,
    spectral_abscissa,
)
from validation.loop import metrics
from validation.loop.scenario import Scenario
from validation.loop.simulate import Run, simulate

DIVERGED_FRACTION = 0.5  # observed margin: a run diverged if final error >= this x initial
MARGIN_SEARCH_FACTOR = 1.5  # the observed-margin bisection starts at this x the exact margin
CHECK_FACTORS = (0.95, 1.05)  # delays, relative to the exact margin, at which it is confirmed
GROWTH_PERIODS = 24  # simulated horizon, in periods of the crossing frequency


def closed_loop(scenario: Scenario) -> ClosedLoop:
    """Build the per-axis closed loop of Eq. 13 for a scenario's gains and graph."""
    c = scenario.controller
    pi = scenario.build_topology().coupling_matrix(
        np.array(c.feedback_gains), c.coupling_gain, c.coupling_form
    )
    return ClosedLoop(pi, c.position_gain, c.velocity_gain)


def simulated_growth_rate(scenario: Scenario, tau_s: float, horizon_s: float) -> float:
    """Growth rate (1/s) of the simulated error envelope at a fixed delay on the ideal model.

    The rate is ``ln(peak late / peak mid) / (t_late - t_mid)``, the peaks of ``||sigma||``
    (all followers, all states) over the last and the middle sixth of the horizon; positive
    means the formation diverges.
    """
    variant = dataclasses.replace(
        scenario,
        delay=dataclasses.replace(scenario.delay, kind="fixed", tau_s=tau_s),
        gust=dataclasses.replace(scenario.gust, amplitude_mps=0.0),
        simulation=dataclasses.replace(scenario.simulation, horizon_s=horizon_s),
    )
    run = simulate(variant)[0]
    err = np.linalg.norm(run.sigma.reshape(len(run.t_s), -1), axis=1)
    window = len(err) // 6
    mid = slice(len(err) // 2 - window, len(err) // 2)
    late = slice(len(err) - window, len(err))
    peak_mid, peak_late = err[mid].max(), err[late].max()
    dt = run.t_s[late].mean() - run.t_s[mid].mean()
    return float(np.log(peak_late / peak_mid) / dt)


def stability_result(scenario: Scenario, simulate_checks: bool = True) -> dict[str, Any]:
    """Compute the stability guarantees of a scenario as a JSON-ready dict (``wingman stability``).

    Parameters
    ----------
    scenario : Scenario
        Gains, graph, coupling form and delay.
    simulate_checks : bool, optional
        Also simulate just below and above the exact margin.

    Returns
    -------
    dict
        ``exact_delay_margin_s``, ``crossing_frequency_rad_s``, ``lmi_max_tau_s``,
        ``norm_bound_max_tau_s``, ``spectral_abscissa`` and ``stable_at_tau`` at the scenario's
        delay, ``modes``, ``solver``, ``checks``, ``timing_s`` and ``notes``.
    """
    loop = closed_loop(scenario)
    tau = scenario.nominal_tau_s()
    notes: list[str] = []
    timing: dict[str, float] = {}

    start = time.perf_counter()
    margin, omega, modes = exact_delay_margin(loop)
    timing["exact_margin"] = time.perf_counter() - start
    if margin == 0:
        notes.append(
            "the delay-free loop is unstable (an eigenvalue of Pi gives a root in the "
            "right half-plane): delay margin 0, nothing to certify"
        )

    start = time.perf_counter()
    lmi_tau, cert, solves = (0.0, None, []) if margin == 0 else lmi_max_tau(loop, margin)
    if margin > 0 and cert is None:
        notes.append("the LMI is infeasible even as tau -> 0: it certifies no delay")
    at_tau = DelayLmi(loop.m, loop.n).solve(tau) if tau > 0 and margin > 0 else None
    timing["lmi_bisection"] = time.perf_counter() - start
    source = at_tau if at_tau is not None and at_tau.feasible else cert
    norm_tau = norm_bound_max_tau(loop, source.q, source.r) if source is not None else 0.0
    eye = np.eye(loop.m.shape[0])
    notes.append(
        "Eq. 26-27 is sufficient only for the block tau N^T R N - Q < 0 of the printed "
        "Eq. 25, for the Q and R it is given; it is not a stability guarantee"
    )

    start = time.perf_counter()
    checks: dict[str, Any] = {"spectral_abscissa_at_tau": spectral_abscissa(loop, tau)}
    taus = [f * margin for f in CHECK_FACTORS]
    for name, t in zip(("below", "above"), taus if margin > 0 else [], strict=False):
        checks[f"tau_{name}_s"] = t
        checks[f"spectral_abscissa_{name}"] = spectral_abscissa(loop, t)
    timing["spectral_check"] = time.perf_counter() - start

    if simulate_checks and margin > 0:
        start = time.perf_counter()
        rate = scenario.simulation.rate_hz
        horizon = math.ceil(GROWTH_PERIODS * 2 * math.pi / omega)
        for name, t, rnd in zip(("below", "above"), taus, (math.floor, math.ceil), strict=True):
            t_grid = rnd(t * rate) / rate  # delays must lie on the control grid
            checks[f"simulated_tau_{name}_s"] = t_grid
            checks[f"simulated_growth_rate_{name}_per_s"] = simulated_growth_rate(
                scenario, t_grid, horizon
            )
        checks["simulated_horizon_s"] = float(horizon)
        timing["simulation_check"] = time.perf_counter() - start

    abscissa = checks["spectral_abscissa_at_tau"]
    return {
        "scenario": scenario.name,
        "tau_s": tau,
        "coupling_gain": scenario.controller.coupling_gain,
        "coupling_form": scenario.controller.coupling_form,
        "exact_delay_margin_s": margin,
        "crossing_frequency_rad_s": omega,
        "lmi_max_tau_s": lmi_tau,
        "norm_bound_max_tau_s": norm_tau,
        "norm_bound_identity_max_tau_s": norm_bound_max_tau(loop, eye, eye),
        "spectral_abscissa": abscissa,
        "stable_at_tau": bool(margin > 0 and tau < margin and abscissa < 0),
        "lmi_certifies_tau": bool(at_tau.feasible if at_tau is not None else lmi_tau > 0),
        "modes": [
            {
                "eigenvalue": {"re": m.eigenvalue.real, "im": m.eigenvalue.imag},
                "delay_margin_s": m.delay_margin_s,
                "crossing_frequency_rad_s": m.crossing_frequency_rad_s,
                "stable_without_delay": m.stable_without_delay,
            }
            for m in modes
        ],
        "solver": {
            "name": solves[-1].solver if solves else None,
            "status": cert.status if cert is not None else (solves[0].status if solves else None),
            "time_s": sum(s.solve_time_s for s in solves),
            "solves": len(solves),
        },
        "checks": checks,
        "timing_s": timing,
        "notes": notes,
    }


def _diverged(run: Run) -> bool:
    err = metrics.position_error_norm(run)
    return run.failure is not None or err[-1].max() >= DIVERGED_FRACTION * err[0].max()


def observed_delay_margin(
    scenario: Scenario, config: AircraftConfig | None, hi_s: float, tol_steps: int = 3
) -> dict[str, Any]:
    """Observed delay margin: bisect a fixed tau (on the control grid) until the formation diverges.

    Diverged means: the run left the envelope, or its final error is at least
    ``DIVERGED_FRACTION`` of the initial one. ``config=None`` observes the ideal model;
    otherwise the scenario is flown on that aircraft (:func:`validation.loop.flight.fly`).

    Returns
    -------
    dict
        ``observed_margin_s`` (middle of the final bracket, or None if ``hi_s`` did not
        diverge, then ``at_least_s``), ``bracket_s`` and the delays ``tried``.
    """
    from validation.loop.flight import fly

    rate = scenario.simulation.rate_hz

    def diverged(steps: int) -> bool:
        delay = dataclasses.replace(scenario.delay, kind="fixed", tau_s=steps / rate)
        s = dataclasses.replace(scenario, delay=delay)
        return _diverged(fly(s, config)[0] if config else simulate(s)[0])

    lo, hi = 0, math.ceil(hi_s * rate)
    tried = []
    if not diverged(hi):
        return {"observed_margin_s": None, "at_least_s": hi / rate, "tried": [hi / rate]}
    while hi - lo > tol_steps:
        mid = (lo + hi) // 2
        tried.append(mid / rate)
        if diverged(mid):
            hi = mid
        else:
            lo = mid
    return {
        "observed_margin_s": 0.5 * (lo + hi) / rate,
        "bracket_s": [lo / rate, hi / rate],
        "tried": tried,
    }
