"""Stability guarantees of a scenario, side by side and checked against simulation.

The numbers for the delay (``wingman stability``): the largest delay the Lyapunov-Krasovskii
LMIs certify (Jensen, Wirtinger, Bessel-Legendre; an interval LMI for the random delay), the
delay the Eq. 26-27 norm bound allows, the exact delay margin of the continuous loop (Eq. 13)
and of the loop as simulated (sampled, zero-order hold); the margin is confirmed by the
spectral abscissa and by simulated growth rates just below and above it. The observed margins
of the plants come from :mod:`validation.studies.margins` (one mechanism, the held criterion).
See :mod:`controllers.stability` for the derivations.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np
from wingman.controllers.norm_bound import norm_bound_range
from wingman.controllers.stability import (
    MAX_WHOLE_LMI_STATES,
    ClosedLoop,
    DelayLmi,
    DelaySystem,
    LegendreDelayLmi,
    discrete_delay_margin,
    discrete_spectral_radius,
    distinct_eigenvalues,
    exact_delay_margin,
    lmi_bessel_max_tau,
    lmi_interval_max_tau,
    lmi_max_tau,
    lmi_wirtinger_max_tau,
    network_spectral_radius,
    norm_bound_max_tau,
    observer_spectral_radius,
    spectral_abscissa,
)
from wingman.controllers.string_stability import string_result
from wingman.validation.loop.parts import observer_correction
from wingman.validation.loop.scenario import MAX_SAMPLES, DelaySpec, Scenario
from wingman.validation.loop.simulate import simulate

CHECK_FACTORS = (0.95, 1.05)  # delays, relative to the exact margin, at which it is confirmed
GROWTH_PERIODS = 24  # simulated horizon, in periods of the crossing frequency
# Largest delay step of the sampled loop's exact checks: a step adds a root to every mode's
# polynomial, and the margin scan solves one polynomial per step up to the first unstable one
# (600 steps: 10 s at 60 Hz, about 30 s of roots; the paper's margin is 110 steps).
MAX_DISCRETE_STEPS = 600
# Root searches of the sampled check (distinct modes of Pi x delay steps scanned): a chain has
# one mode whatever its length; a 256-follower ring has 129, 95 s of roots.
MAX_DISCRETE_ROOTS = 4000
MAX_NETWORK_STATES = 4000  # states of the network loop (latency + broadcast steps of history)
# Distinct blocks of Pi's decomposition the LMIs are solved over (equal blocks count once: a
# chain of any length has one). A 32-follower ring has 17 and its interval LMI alone took
# 125 s; a 256-follower ring, 129, past 5 min and 5 GB.
MAX_LMI_BLOCKS = 16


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
        gust=dataclasses.replace(scenario.gust, amplitude_mps=0.0, vector_mps=()),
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


def _interval_range(scenario: Scenario) -> tuple[float, float]:
    """Delay range for the time-varying certificate: the scenario's random range, else the paper's.

    The paper's range (Sec. 5.3, 0.15-0.25 s) is :class:`DelaySpec`'s default.
    """
    d = scenario.delay if scenario.delay.kind == "random" else DelaySpec()
    return d.min_s, d.max_s


def _discrete_checks(
    scenario: Scenario, loop: ClosedLoop, tau_s: float, exact_margin_s: float
) -> dict[str, Any]:
    """Sampled-loop margin, radius at the scenario's delay step, and the observer's radius.

    Steps above :data:`MAX_DISCRETE_STEPS` are not examined: the radius there and a margin
    beyond the cap are reported as None (with a note from :func:`stability_result`).
    """
    dt = scenario.dt_s
    scan = min(math.ceil(2.0 * exact_margin_s / dt) + 10, MAX_DISCRETE_STEPS)
    modes = len(distinct_eigenvalues(loop.pi))
    steps = round(tau_s / dt)
    observer = observer_spectral_radius(
        scenario.build_topology(), observer_correction(scenario), dt
    )
    if modes * scan > MAX_DISCRETE_ROOTS:  # not computed: stability_result says so
        return {
            "discrete_delay_margin_s": None,
            "discrete_delay_margin_steps": None,
            "discrete_first_unstable_step": None,
            "discrete_tau_steps": steps,
            "discrete_spectral_radius_at_tau": None,
            "observer_spectral_radius": observer,
            "sampled_loop_stable_at_tau": None,
            "discrete_steps_examined": None,
            "discrete_modes_skipped": modes,
        }
    margin = discrete_delay_margin(loop, dt, max_steps=scan)
    capped = margin.first_unstable_step is None and scan == MAX_DISCRETE_STEPS
    radius = discrete_spectral_radius(loop, dt, steps) if steps <= MAX_DISCRETE_STEPS else None
    return {
        "discrete_delay_margin_s": None if capped else margin.margin_s,
        "discrete_delay_margin_steps": None if capped else margin.margin_steps,
        "discrete_first_unstable_step": margin.first_unstable_step,
        "discrete_tau_steps": steps,
        "discrete_spectral_radius_at_tau": radius,
        "observer_spectral_radius": observer,
        "sampled_loop_stable_at_tau": None if radius is None else bool(radius < 1 and observer < 1),
        "discrete_steps_examined": MAX_DISCRETE_STEPS if capped else None,
    }


def network_stability(scenario: Scenario, loop: ClosedLoop) -> dict[str, Any]:
    """Exact stability of the sampled loop with per-link delays and the broadcast period.

    For constant per-link delays (``delay.kind = "fixed"`` plus ``delay.link_extra_s``) and a
    broadcast period (``network.broadcast_period_s``) on the linear ideal model, the augmented
    discrete-time system decides stability exactly (:func:`network_spectral_radius`). No
    certificate of the paper, and no exact statement here, covers message loss, jitter,
    timeouts, random delays or switching graphs: for those only the simulated result counts.
    """
    net, d, rate = scenario.network, scenario.delay, scenario.simulation.rate_hz
    lossy = net.loss != "none" or net.jitter_s > 0 or net.timeout_s > 0 or net.link_failure
    if lossy or scenario.topology.schedule or d.kind == "random":
        return {
            "applies": False,
            "why": "no certificate of the paper applies to message loss, jitter, timeouts, "
            "random delays or switching graphs: the simulated result is the only one",
        }
    if not d.link_extra_s and net.broadcast_period_s == 0:
        return {"applies": True, "same_as": "discrete_spectral_radius_at_tau"}
    n = scenario.n_followers
    base = round((d.tau_s if d.kind == "fixed" else 0.0) * rate)
    extra = np.array(d.link_extra_s) if d.link_extra_s else np.zeros((n, n))
    steps = base + np.rint(extra * rate).astype(int)
    np.fill_diagonal(steps, base)
    broadcast = max(1, round(net.broadcast_period_s * rate))
    states = loop.m.shape[0] * (int(steps.max()) + broadcast)
    if states > MAX_NETWORK_STATES:
        return {
            "applies": True,
            "computed": False,
            "why": f"the network loop's exact check needs {states} states, more than the cap "
            f"of {MAX_NETWORK_STATES}: not computed, the simulated result is the only one",
        }
    radius = network_spectral_radius(loop, scenario.dt_s, steps, broadcast)
    return {
        "applies": True,
        "spectral_radius_per_step": radius,
        "growth_rate_per_s": math.log(radius) * rate,
        "stable": bool(radius < 1),
        "broadcast_steps": broadcast,
    }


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
        ``exact_delay_margin_s``, ``crossing_frequency_rad_s``, ``lmi_max_tau_s`` (Jensen),
        ``lmi_wirtinger_max_tau_s``, ``lmi_bessel_max_tau_s`` (second order),
        ``lmi_interval_max_tau_s`` for ``lmi_interval_min_tau_s`` (any rate of variation),
        ``norm_bound_max_tau_s``, ``spectral_abscissa`` and ``decay_rate_per_s`` (the same
        rightmost root) and ``stable_at_tau`` at the scenario's delay; for the loop as sampled
        (:mod:`controllers.stability`, last section): ``discrete_delay_margin_s`` / ``_steps``,
        ``discrete_spectral_radius_at_tau`` at the scenario's delay step,
        ``observer_spectral_radius`` and ``sampled_loop_stable_at_tau``; ``modes``, ``solver``,
        ``checks``, ``timing_s`` and ``notes``.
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
    system = DelaySystem.from_loop(loop)
    lmis = margin > 0 and system.distinct_blocks <= MAX_LMI_BLOCKS
    if margin > 0 and not lmis:
        notes.append(
            f"the LMIs would be solved over {system.distinct_blocks} distinct blocks of Pi "
            f"(its modes or Schur blocks), more than the cap of {MAX_LMI_BLOCKS}: not computed "
            "(the exact margin is, mode by mode)"
        )
    lmi_tau, cert, solves = lmi_max_tau(loop, margin) if lmis else (0.0, None, [])
    if lmis and cert is None:
        notes.append("the LMI is infeasible even as tau -> 0: it certifies no delay")
    triangular = system.triangular
    blockwise = loop.m.shape[0] > MAX_WHOLE_LMI_STATES or triangular
    at_tau = None
    if tau > 0 and lmis:
        lmi = LegendreDelayLmi(system, 0) if blockwise else None
        at_tau = lmi.solve(tau) if lmi else DelayLmi(loop.m, loop.n).solve(tau)
    timing["lmi_bisection"] = time.perf_counter() - start
    source = at_tau if at_tau is not None and at_tau.feasible else cert
    norm_tau = norm_bound_max_tau(loop, source.q, source.r) if source is not None else 0.0
    if margin > 0 and not lmis:
        lmi_tau = norm_tau = None
    norm_range = None  # the bound over every certificate feasible at tau (Eq. 26-27)
    if loop.m.shape[0] <= MAX_WHOLE_LMI_STATES and tau > 0:
        norm_range = norm_bound_range(loop, tau)
        if norm_range["max_s"] is not None and norm_range["max_s"] > margin > 0:
            notes.append(
                f"Eq. 26-27 is no stability test: over the certificates feasible at tau it "
                f"ranges from {norm_range['min_s']:.3g} to {norm_range['max_s']:.4g} s, above the "
                f"exact margin {margin:.4g} s"
            )
    if triangular:
        norm_tau = None
        notes.append(
            "Pi has no well-conditioned modal form (a chain's is defective): the LMIs certify "
            "the diagonal blocks of its real Schur form, a cascade, and Eq. 26-27 is not computed"
        )
    eye = np.eye(loop.m.shape[0])
    notes.append(
        "Eq. 26-27 is sufficient only for the block tau N^T R N - Q < 0 of the printed "
        "Eq. 25, for the Q and R it is given; it is not a stability guarantee"
    )

    skipped = None if margin > 0 and not lmis else 0.0  # not computed, or none certified
    start = time.perf_counter()
    wirtinger_tau = lmi_wirtinger_max_tau(loop, margin)[0] if lmis else skipped
    timing["lmi_wirtinger"] = time.perf_counter() - start
    start = time.perf_counter()
    bessel_tau = lmi_bessel_max_tau(loop, margin)[0] if lmis else skipped
    timing["lmi_bessel"] = time.perf_counter() - start
    start = time.perf_counter()
    interval_min, interval_max = _interval_range(scenario)
    interval_tau = (
        lmi_interval_max_tau(loop, interval_min, margin)[0]
        if lmis and margin > interval_min
        else skipped
    )
    timing["lmi_interval"] = time.perf_counter() - start

    start = time.perf_counter()
    discrete = _discrete_checks(scenario, loop, tau, margin)
    timing["discrete"] = time.perf_counter() - start

    start = time.perf_counter()
    checks: dict[str, Any] = {"spectral_abscissa_at_tau": spectral_abscissa(loop, tau)}
    taus = [f * margin for f in CHECK_FACTORS]
    for name, t in zip(("below", "above"), taus if margin > 0 else [], strict=False):
        checks[f"tau_{name}_s"] = t
        checks[f"spectral_abscissa_{name}"] = spectral_abscissa(loop, t)
    timing["spectral_check"] = time.perf_counter() - start

    rate = scenario.simulation.rate_hz
    horizon = math.ceil(GROWTH_PERIODS * 2 * math.pi / omega) if omega > 0 else math.inf
    if simulate_checks and margin > 0 and horizon * rate >= MAX_SAMPLES:
        simulate_checks = False
        notes.append(
            f"the growth-rate check would simulate {horizon:.3g} s ({GROWTH_PERIODS} periods of "
            f"the crossing frequency), more than the cap of {MAX_SAMPLES} samples: not run"
        )
    if simulate_checks and margin > 0:
        start = time.perf_counter()
        for name, t, rnd in zip(("below", "above"), taus, (math.floor, math.ceil), strict=True):
            t_grid = rnd(t * rate) / rate  # delays must lie on the control grid
            checks[f"simulated_tau_{name}_s"] = t_grid
            checks[f"simulated_growth_rate_{name}_per_s"] = simulated_growth_rate(
                scenario, t_grid, horizon
            )
        checks["simulated_horizon_s"] = float(horizon)
        timing["simulation_check"] = time.perf_counter() - start

    abscissa = checks["spectral_abscissa_at_tau"]
    network = network_stability(scenario, loop)
    if "why" in network:
        notes.append(network["why"])
    if discrete["discrete_steps_examined"]:
        notes.append(
            f"the sampled loop is stable at every delay step up to the cap of "
            f"{MAX_DISCRETE_STEPS}; its margin beyond is not computed"
        )
    skipped_modes = discrete.pop("discrete_modes_skipped", None)
    if skipped_modes:
        notes.append(
            f"the sampled loop's exact check would find the roots of {skipped_modes} distinct "
            f"modes of Pi at each of up to {MAX_DISCRETE_STEPS} delay steps, more than the cap "
            f"of {MAX_DISCRETE_ROOTS} root searches: not computed"
        )
    elif discrete["discrete_spectral_radius_at_tau"] is None:
        notes.append(
            f"the scenario's delay is {discrete['discrete_tau_steps']} control steps, more than "
            f"the {MAX_DISCRETE_STEPS} the sampled loop's exact check examines: not computed"
        )
    if discrete["discrete_delay_margin_s"] is not None and margin > 0:
        side = "below" if discrete["discrete_delay_margin_s"] < margin else "at or above"
        notes.append(
            f"the loop as simulated (sampled at {scenario.simulation.rate_hz} Hz, zero-order "
            f"hold) is stable up to {discrete['discrete_delay_margin_steps']} delay steps, "
            f"{side} the continuous exact margin"
        )
    return {
        "scenario": scenario.name,
        "tau_s": tau,
        "coupling_gain": scenario.controller.coupling_gain,
        "coupling_form": scenario.controller.coupling_form,
        "exact_delay_margin_s": margin,
        "crossing_frequency_rad_s": omega,
        "lmi_max_tau_s": lmi_tau,
        "lmi_wirtinger_max_tau_s": wirtinger_tau,
        "lmi_bessel_max_tau_s": bessel_tau,
        "lmi_interval_min_tau_s": interval_min,
        "lmi_interval_max_tau_s": interval_tau,
        "lmi_interval_certifies_range": None
        if interval_tau is None
        else bool(interval_tau >= interval_max > 0),
        "norm_bound_max_tau_s": norm_tau,
        "norm_bound_range_s": norm_range,
        "norm_bound_identity_max_tau_s": norm_bound_max_tau(loop, eye, eye),
        "spectral_abscissa": abscissa,
        "decay_rate_per_s": abscissa,
        "stable_at_tau": bool(margin > 0 and tau < margin and abscissa < 0),
        "lmi_certifies_tau": None
        if lmi_tau is None
        else bool(at_tau.feasible if at_tau is not None else lmi_tau > 0),
        **discrete,
        "network": network,
        "string_stability": string_result(loop, tau, margin),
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
