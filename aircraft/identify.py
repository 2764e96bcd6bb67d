"""Identify an aircraft's authority and derive its inner-loop gains (repeatable procedure).

``wingman identify NAME [--write]`` trims ``aircraft/NAME.toml`` at its trim point in
JSBSim and measures, with open-loop steps from trim:

* along-track authority: the along-track specific force ``(T - D)/m`` 3 s after a step to full
  throttle and to idle (elevator held);
* throttle sensitivity ``k_t`` (m/s^2 per unit throttle, from the full-throttle step);
* roll sensitivity ``k_a``: roll rate 0.5 s after aileron steps of +-0.05, per unit aileron;
* load sensitivity ``k_e``: ``Nz`` 0.5 s after elevator steps of +-0.1, per unit.

Lateral and vertical authority follow from the protection limits: ``g tan(phi_max)``,
``(n_max - 1) g`` and ``(1 - n_min) g``. The gains are then set by fixed rules that give each
loop a chosen bandwidth: bank ``1.5 / k_a`` (1.5 rad/s), roll damping ``0.3 / k_a``, load factor
``0.15 / |k_e|`` proportional and ``2.0 / |k_e|`` integral, pitch damping ``0.5 / |k_e|``,
throttle feed-forward ``1 / k_t`` with ``3 / k_t`` proportional and ``1 / k_t`` integral on the
along-track error, and a slow integral (``LIFT_I_PER_S``) on the measured lift-vector error.
Finally the closed inner loops, flying east, get an acceleration step on each axis (1 m/s^2;
along track half the thrust authority); the slowest 63 % rise time is written as ``lag_s``
(the inner-loop lag the gap decomposition uses). ``--write`` rewrites the ``[authority]`` and
``[gains]`` tables of the TOML file.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np

from aircraft.adapter import JSBSimAircraft
from aircraft.config import AircraftConfig, AuthoritySpec, GainsSpec
from aircraft.inner_loops import system_parameters
from aircraft.inversion import path_matrix, to_path

FDM_DT_S = 1.0 / 120.0
CONTROL_DT_S = 1.0 / 60.0
LAT_RAD, LON_RAD = math.radians(47.0), math.radians(8.0)
STEP_MPS2 = 1.0
ELEVATOR_STEP = 0.1
LIFT_I_PER_S = 0.1


def _trimmed(config: AircraftConfig, seed: int = 1) -> JSBSimAircraft:
    t = config.trim
    return JSBSimAircraft(
        config.model,
        FDM_DT_S,
        LAT_RAD,
        LON_RAD,
        t.altitude_m,
        t.speed_mps,
        math.radians(90.0),
        t.mixture,
        seed,
        t.payload_kg,
    )


def _path_force(ac: JSBSimAircraft) -> tuple[float, float, float]:
    s = ac.state
    return to_path(path_matrix(s.v_enu_mps), s.specific_force_enu_mps2)


def _open_loop(
    config: AircraftConfig, control: str, delta: float, seconds: float
) -> JSBSimAircraft:
    ac = _trimmed(config)
    c = dict(ac.trim_controls)
    c[control] = min(1.0, max(0.0 if control == "throttle" else -1.0, c[control] + delta))
    ac.write_controls(**c)
    ac.run(round(seconds / FDM_DT_S))
    ac.read()
    return ac


def measure_authority(config: AircraftConfig) -> tuple[AuthoritySpec, dict[str, float]]:
    """Open-loop steps at trim: authority and the sensitivities the gain rules need."""
    ac = _trimmed(config)
    thr0, g = ac.trim_controls["throttle"], ac.gravity_mps2
    full = _path_force(_open_loop(config, "throttle", 1.0, 3.0))[0]
    idle = _path_force(_open_loop(config, "throttle", -1.0, 3.0))[0]
    k_t = full / max(1e-3, 1.0 - thr0)
    # Symmetric steps large enough to pass actuator hysteresis (the c172x elevator has 3 deg).
    k_a = (
        _open_loop(config, "aileron", 0.05, 0.5).state.p_rad_s
        - _open_loop(config, "aileron", -0.05, 0.5).state.p_rad_s
    ) / 0.1
    k_e = (
        _open_loop(config, "elevator", ELEVATOR_STEP, 0.5).state.load_factor
        - _open_loop(config, "elevator", -ELEVATOR_STEP, 0.5).state.load_factor
    ) / (2 * ELEVATOR_STEP)
    lim = config.limits
    auth = AuthoritySpec(
        along_track_max_mps2=round(float(full), 3),
        along_track_min_mps2=round(float(idle), 3),
        lateral_mps2=round(g * math.tan(math.radians(lim.bank_max_deg)), 3),
        vertical_up_mps2=round((lim.load_factor_max - 1.0) * g, 3),
        vertical_down_mps2=round((1.0 - lim.load_factor_min) * g, 3),
    )
    return auth, {"k_t": k_t, "k_a": k_a, "k_e": k_e}


def gains_from(sens: dict[str, float], lag_s: float = 0.0) -> GainsSpec:
    """Inner-loop gains from the identified sensitivities (the rules of the module docstring)."""
    k_t, k_a, k_e = float(sens["k_t"]), float(sens["k_a"]), abs(float(sens["k_e"]))
    return GainsSpec(
        bank_p=round(1.5 / k_a, 4),
        roll_rate_d=round(0.3 / k_a, 4),
        load_p=round(0.15 / k_e, 4),
        load_i=round(2.0 / k_e, 4),
        pitch_rate_d=round(0.5 / k_e, 4),
        thrust_ff=round(1.0 / k_t, 4),
        thrust_p=round(3.0 / k_t, 4),
        thrust_i=round(1.0 / k_t, 4),
        sideslip_p=2.0,
        lift_i=LIFT_I_PER_S,
        lag_s=lag_s,
    )


def acceleration_step(
    config: AircraftConfig, axis: int, step_mps2: float = STEP_MPS2, seconds: float = 6.0
) -> tuple[np.ndarray, np.ndarray]:
    """Closed inner loops, trimmed flying east: step of ``step_mps2`` on ENU ``axis`` at t = 0.

    Returns the time (s) and the achieved acceleration on that axis (m/s^2), sampled at the
    control period.
    """
    ac = _trimmed(config)
    ac.engage_inner_loops(
        system_parameters(config, ac.trim_controls, CONTROL_DT_S, ac.gravity_mps2)
    )
    steps = round(CONTROL_DT_S / FDM_DT_S)
    u = [0.0, 0.0, 0.0]
    u[axis] = step_mps2
    out = []
    for _ in range(round(seconds / CONTROL_DT_S)):
        ac.command(*u)
        ac.run(steps)
        s = ac.read()
        acc = list(s.specific_force_enu_mps2)
        acc[2] -= ac.gravity_mps2
        out.append(acc[axis])
    ac.close()
    return CONTROL_DT_S * np.arange(1, len(out) + 1), np.array(out)


def step_size_mps2(config: AircraftConfig, axis: int) -> float:
    """Step used on each ENU axis: ``STEP_MPS2``, or half the thrust authority along track."""
    if axis == 0:
        return min(STEP_MPS2, 0.5 * config.authority.along_track_max_mps2)
    return STEP_MPS2


def rise_time_s(t_s: np.ndarray, achieved: np.ndarray, target: float) -> float:
    """First time the achieved value reaches 63 % of the target (inf if never)."""
    hit = (
        np.flatnonzero(achieved >= 0.63 * target)
        if target > 0
        else np.flatnonzero(achieved <= 0.63 * target)
    )
    return float(t_s[hit[0]]) if hit.size else math.inf


def identify(config: AircraftConfig) -> tuple[AircraftConfig, dict]:
    """Run the whole procedure; returns the updated config and a report of what was measured."""
    auth, sens = measure_authority(config)
    updated = dataclasses.replace(config, authority=auth, gains=gains_from(sens))
    rises = {}
    for axis, name in enumerate(("east", "north", "up")):
        step = step_size_mps2(updated, axis)
        t, a = acceleration_step(updated, axis, step)
        rises[name] = rise_time_s(t, a, step)
    lag = round(max(rises.values()), 3)
    updated = dataclasses.replace(updated, gains=gains_from(sens, lag))
    return updated, {"sensitivities": sens, "rise_time_s": rises}


def toml_table(name: str, spec) -> str:
    """Render a dataclass as a TOML table."""
    body = "\n".join(f"{f.name} = {getattr(spec, f.name)!r}" for f in dataclasses.fields(spec))
    return f"[{name}]\n{body}\n"


def write_tables(path, config: AircraftConfig) -> None:
    """Replace the ``[authority]`` and ``[gains]`` tables of an aircraft TOML file."""
    text = path.read_text()
    for name in ("authority", "gains"):
        table = toml_table(name, getattr(config, name))
        text = re.sub(rf"\[{name}\]\n(?:[^\[]*\n)?", table + "\n", text, count=1)
    path.write_text(text)
