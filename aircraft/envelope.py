"""Envelope failures: a JSBSim run that leaves the envelope ends as data, never as a pass."""

from __future__ import annotations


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
