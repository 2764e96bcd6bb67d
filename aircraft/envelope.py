"""Envelope failures: a JSBSim run that leaves the envelope ends as data, never as a pass."""

from __future__ import annotations

import math


class TrimFailureError(RuntimeError):
    """JSBSim could not trim an aircraft at the requested point."""

    def __init__(self, aircraft: str, altitude_m: float, speed_mps: float, detail: str) -> None:
        super().__init__(
            f"trim failed for {aircraft} at {altitude_m:.0f} m, {speed_mps:.1f} m/s: {detail}"
        )
        self.aircraft, self.altitude_m, self.speed_mps = aircraft, altitude_m, speed_mps


class EnvelopeExceeded(RuntimeError):
    """An aircraft left the envelope (ground, stall, overspeed, load factor, bank, NaN).

    Parameters
    ----------
    reason : str
        One of ``ground``, ``stall``, ``overspeed``, ``load_factor``, ``bank``, ``nan``.
    time_s : float
        Simulation time of the failure.
    aircraft : str
        Which aircraft (``UAV0`` is the leader).
    detail : str
        The value that broke the limit.
    """

    def __init__(self, reason: str, time_s: float, aircraft: str, detail: str) -> None:
        super().__init__(f"{aircraft} left the envelope at {time_s:.2f} s: {reason} ({detail})")
        self.reason, self.time_s, self.aircraft, self.detail = reason, time_s, aircraft, detail

    def as_dict(self) -> dict:
        """JSON-ready ``{reason, time_s, aircraft, detail}``."""
        return {
            "reason": self.reason,
            "time_s": self.time_s,
            "aircraft": self.aircraft,
            "detail": self.detail,
        }


def stall_speed_cas_mps(stall, load_factor: float, weight_n: float) -> float:
    """Stall speed (calibrated) at a load factor and weight: ``V_S1g sqrt(|n| W / W_id)``.

    ``stall`` is the airframe's :class:`~aircraft.config.StallSpec` (its 1-g stall speed
    ``speed_1g_cas_mps`` at the weight ``weight_n`` of the identification): the lift
    ``n W = CL_max q S`` at the stall, ``q`` the dynamic pressure of the equivalent airspeed,
    ``n`` the wing's lift over the weight (the aerodynamic load factor).
    """
    return stall.speed_1g_cas_mps * math.sqrt(abs(load_factor) * weight_n / stall.weight_n)


def envelope_failure(
    limits,
    stall,
    weight_n: float,
    agl_m: float,
    alpha_rad: float,
    cas_mps: float,
    load_factor: float,
    bank_rad: float,
    finite: bool,
    lift_load_factor: float | None = None,
) -> tuple[str, str] | None:
    """The first failure limit an aircraft state breaks, ``(reason, detail)``, or None.

    In order: ``nan`` (a non-finite state), ``ground`` (below ``floor_agl_m``), ``stall``
    (alpha beyond the airframe's stall alpha, or calibrated airspeed below the stall speed at
    the wing's load factor ``lift_load_factor``, :func:`stall_speed_cas_mps`: the lift past
    ``CL_max q S``), ``overspeed`` (beyond ``vne_cas_mps``), ``load_factor`` (``Nz`` beyond
    ``fail_load_factor``) and ``bank``. The limits come from the airframe: ``[limits]`` and the
    ``[stall]`` that ``wingman identify`` measures on JSBSim.
    """
    if not finite:
        return "nan", "non-finite state"
    if agl_m < limits.floor_agl_m:
        return "ground", f"{agl_m:.1f} m above ground"
    alpha_deg = math.degrees(alpha_rad)
    if alpha_deg > stall.alpha_deg:
        return "stall", f"alpha {alpha_deg:.1f} deg beyond the stall alpha {stall.alpha_deg:g}"
    n_lift = load_factor if lift_load_factor is None else lift_load_factor
    v_stall = stall_speed_cas_mps(stall, n_lift, weight_n)
    if cas_mps < v_stall:
        return "stall", (
            f"calibrated airspeed {cas_mps:.1f} m/s below the stall speed {v_stall:.1f} m/s "
            f"at the wing's load factor {n_lift:.2f}"
        )
    if cas_mps > limits.vne_cas_mps:
        return "overspeed", f"calibrated airspeed {cas_mps:.1f} m/s beyond VNE"
    if abs(load_factor) > limits.fail_load_factor:
        return "load_factor", f"n = {load_factor:.2f}"
    if abs(math.degrees(bank_rad)) > limits.fail_bank_deg:
        return "bank", f"bank {math.degrees(bank_rad):.0f} deg"
    return None
