"""The Aerosonde model (aircraft/models/aerosonde) against its source.

Source: R. W. Beard and T. W. McLain, "Small Unmanned Aircraft: Theory and Practice", Princeton
University Press, 2012: the equations of motion of Chapter 3, the forces and moments of Chapter
4 with the Aerosonde's coefficients of Appendix E (Table E.2), the updated propulsion model of
the book's supplementary material (a 20 in propeller, a brushless DC motor), and Chapter 5's
trim (level flight at Va = 25 m/s, the source's density 1.2682 kg/m^3, g = 9.81 m/s^2) and
linear models (the Jacobian at that trim, longitudinal states u, w, q, theta and lateral v, p,
r, phi). The book prints no trim table for this combination of airframe and propulsion, so the
source's trim and modes are computed here from its own equations (:func:`source_derivatives`),
independently of JSBSim.

JSBSim flies the model at the source's density (300 m with the temperature offset that gives
1.2682 kg/m^3), trimmed by the adapter's Newton trim; its modes are the eigenvalues of a
perturbation Jacobian of JSBSim's own accelerations (each state perturbed through the initial
condition, the motor and propeller settled with the motion held: the source's propeller speed is
the motor's equilibrium). JSBSim's ``FGLinearization`` is not used: it holds the thrust when the
airspeed is perturbed (its speed derivative is the drag's alone), which takes the propeller's
share out of the phugoid's damping.
"""

import math

import numpy as np
import pytest
from scipy.optimize import fsolve
from wingman.aircraft.adapter import (
    FT_PER_M,
    M_PER_FT,
    PROPERTIES,
    JSBSimAircraft,
)
from wingman.aircraft.atmosphere import LAPSE_K_PER_M, P0_PA, R_J_PER_KG_K, T0_K
from wingman.aircraft.earth import G0_MPS2
from wingman.validation.loop.scenario import load_aircraft

# Table E.2 of the source, and the updated propulsion model (see the module docstring)
SRC = dict(
    m=13.5, Jx=0.8244, Jy=1.135, Jz=1.759, Jxz=0.1204, S=0.55, b=2.8956, c=0.18994,
    rho=1.2682, g=9.81, e=0.9, M=50.0, alpha0=0.4712,
    CL0=0.28, CLa=3.45, CLq=0.0, CLde=-0.36, CDp=0.0437, CDq=0.0, CDde=0.0,
    Cm0=-0.02338, Cma=-0.38, Cmq=-3.6, Cmde=-0.5,
    CYb=-0.98, CYp=0.0, CYr=0.0, CYda=0.0, CYdr=-0.17,
    Clb=-0.12, Clp=-0.26, Clr=0.14, Clda=0.08, Cldr=0.105,
    Cnb=0.25, Cnp=0.022, Cnr=-0.35, Cnda=0.06, Cndr=-0.032,
    D=0.508, KV=60 / (2 * math.pi * 145), KQ=60 / (2 * math.pi * 145), R=0.042, i0=1.5,
    Vmax=44.4, CT0=0.09357, CT1=-0.06044, CT2=-0.1079, CQ0=0.005230, CQ1=0.004970, CQ2=-0.01664,
)  # fmt: skip
VA_MPS = 25.0
ALT_M = 300.0
DT_S = 1 / 120
SETTLE_S = 0.5  # the motor and propeller settle in 0.03 s (time constant)

# Tolerances of the trim comparison, about three times the differences measured (JSBSim 1.3.3:
# alpha 4.712 against 4.717 deg, elevator -6.260 against -6.264 deg, throttle 0.7796 against
# 0.7815, thrust 11.171 against 11.172 N, 4948 against 4960 rpm). JSBSim's gravity at 47 deg N
# with the Earth's rotation is 9.80 m/s^2 against the source's 9.81 (0.1 % of the lift); its
# propeller's advance ratio uses the body-axis airspeed u = Va cos(alpha) (0.3 % on J), its
# thrust tables are the source's quadratics interpolated every 0.025 in J.
TRIM_ALPHA_TOL_DEG = 0.02
TRIM_ELEVATOR_TOL_DEG = 0.02
TRIM_THROTTLE_TOL = 0.005
TRIM_THRUST_TOL = 0.005  # relative
# Tolerances of the modes (eigenvalues), several times the differences measured (at most 0.13 %
# of the natural frequency, the dutch roll's, and 0.002 of damping, the phugoid's): JSBSim's
# wind axes rotate with beta where the source's lift and drag are in the stability frame (its
# drag adds to the side force with beta), its Earth is round and rotating, its inertia and
# forces pass through its unit conversions, its trim holds no sideslip.
MODE_TOL = {  # relative error of |lambda| (natural frequency) and absolute error of damping
    "short period": (0.01, 0.005),
    "phugoid": (0.01, 0.01),
    "roll": (0.01, None),
    "spiral": (0.02, None),
    "dutch roll": (0.01, 0.005),
}


def _cl(alpha):
    """Lift coefficient of the source: linear, blended into a flat plate past alpha0."""
    p = SRC
    e1 = math.exp(-p["M"] * (alpha - p["alpha0"]))
    e2 = math.exp(p["M"] * (alpha + p["alpha0"]))
    sigma = (1 + e1 + e2) / ((1 + e1) * (1 + e2))
    flat = 2 * math.copysign(1.0, alpha) * math.sin(alpha) ** 2 * math.cos(alpha)
    return (1 - sigma) * (p["CL0"] + p["CLa"] * alpha) + sigma * flat


def _cd(alpha):
    """Drag coefficient of the source: parabolic polar of the linear lift."""
    p = SRC
    ar = p["b"] ** 2 / p["S"]
    return p["CDp"] + (p["CL0"] + p["CLa"] * alpha) ** 2 / (math.pi * p["e"] * ar)


def source_propulsion(va, delta_t):
    """Thrust (N), propeller torque (N m) and speed (rad/s): the motor's equilibrium."""
    p = SRC
    rho, d = p["rho"], p["D"]
    v_in = p["Vmax"] * delta_t
    a = rho * d**5 * p["CQ0"] / (2 * math.pi) ** 2
    b = rho * d**4 * p["CQ1"] * va / (2 * math.pi) + p["KQ"] ** 2 / p["R"]
    c = rho * d**3 * p["CQ2"] * va**2 - p["KQ"] * v_in / p["R"] + p["KQ"] * p["i0"]
    omega = (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)
    n = omega / (2 * math.pi)
    j = va / (n * d)  # advance ratio
    thrust = rho * n**2 * d**4 * (p["CT0"] + p["CT1"] * j + p["CT2"] * j**2)
    torque = rho * n**2 * d**5 * (p["CQ0"] + p["CQ1"] * j + p["CQ2"] * j**2)
    return thrust, torque, omega


def source_derivatives(x, u):
    """The source's equations of motion: d/dt (u, v, w, p, q, r, phi, theta), body axes.

    ``u = (delta_e, delta_a, delta_r, delta_t)``. The propeller's torque rolls the airframe
    the way JSBSim's model turns (negative roll moment).
    """
    p = SRC
    uu, v, w, pr, qr, rr, phi, th = x
    de, da, dr, dt = u
    va = math.sqrt(uu * uu + v * v + w * w)
    alpha, beta = math.atan2(w, uu), math.asin(v / va)
    qs = 0.5 * p["rho"] * va**2 * p["S"]
    ca, sa = math.cos(alpha), math.sin(alpha)
    cl, cd = _cl(alpha), _cd(alpha)
    cx, cz = -cd * ca + cl * sa, -cd * sa - cl * ca
    cxq, czq = -p["CDq"] * ca + p["CLq"] * sa, -p["CDq"] * sa - p["CLq"] * ca
    cxde, czde = -p["CDde"] * ca + p["CLde"] * sa, -p["CDde"] * sa - p["CLde"] * ca
    bq, cq = p["b"] / (2 * va), p["c"] / (2 * va)
    thrust, torque, _ = source_propulsion(va, dt)
    m, g = p["m"], p["g"]
    fx = -m * g * math.sin(th) + qs * (cx + cxq * cq * qr + cxde * de) + thrust
    fy = m * g * math.cos(th) * math.sin(phi) + qs * (
        p["CYb"] * beta + p["CYp"] * bq * pr + p["CYr"] * bq * rr + p["CYda"] * da + p["CYdr"] * dr
    )
    fz = m * g * math.cos(th) * math.cos(phi) + qs * (cz + czq * cq * qr + czde * de)
    ell = (
        qs
        * p["b"]
        * (
            p["Clb"] * beta
            + p["Clp"] * bq * pr
            + p["Clr"] * bq * rr
            + p["Clda"] * da
            + p["Cldr"] * dr
        )
        - torque
    )
    mm = qs * p["c"] * (p["Cm0"] + p["Cma"] * alpha + p["Cmq"] * cq * qr + p["Cmde"] * de)
    n = (
        qs
        * p["b"]
        * (
            p["Cnb"] * beta
            + p["Cnp"] * bq * pr
            + p["Cnr"] * bq * rr
            + p["Cnda"] * da
            + p["Cndr"] * dr
        )
    )
    jx, jy, jz, jxz = p["Jx"], p["Jy"], p["Jz"], p["Jxz"]
    gam = jx * jz - jxz**2
    g1, g2 = jxz * (jx - jy + jz) / gam, (jz * (jz - jy) + jxz**2) / gam
    g3, g4, g8 = jz / gam, jxz / gam, jx / gam
    g5, g6, g7 = (jz - jx) / jy, jxz / jy, ((jx - jy) * jx + jxz**2) / gam
    return np.array([
        rr * v - qr * w + fx / m,
        pr * w - rr * uu + fy / m,
        qr * uu - pr * v + fz / m,
        g1 * pr * qr - g2 * qr * rr + g3 * ell + g4 * n,
        g5 * pr * rr - g6 * (pr**2 - rr**2) + mm / jy,
        g7 * pr * qr - g1 * qr * rr + g4 * ell + g8 * n,
        pr + math.tan(th) * (qr * math.sin(phi) + rr * math.cos(phi)),
        qr * math.cos(phi) - rr * math.sin(phi),
    ])  # fmt: skip


def source_trim():
    """Level flight at 25 m/s: alpha, beta, phi and the four controls (rad, throttle 0-1).

    The six accelerations are zero with no sideslip (as the adapter's trim: the propeller's
    torque is held by the ailerons and a bank of 0.1 deg).
    """

    def residual(z):
        alpha, beta, phi, de, da, dr, dt = z
        x = np.array([
            VA_MPS * math.cos(alpha) * math.cos(beta), VA_MPS * math.sin(beta),
            VA_MPS * math.sin(alpha) * math.cos(beta), 0.0, 0.0, 0.0, phi, alpha,
        ])  # fmt: skip
        return np.r_[source_derivatives(x, (de, da, dr, dt))[:6], beta]

    z, _, ok, msg = fsolve(residual, [0.08, 0, 0, -0.1, 0, 0, 0.7], xtol=1e-13, full_output=True)
    assert ok == 1, msg
    alpha, beta, phi, de, da, dr, dt = z
    x0 = np.array([
        VA_MPS * math.cos(alpha) * math.cos(beta), VA_MPS * math.sin(beta),
        VA_MPS * math.sin(alpha) * math.cos(beta), 0.0, 0.0, 0.0, phi, alpha,
    ])  # fmt: skip
    return x0, np.array([de, da, dr, dt])


def jacobian(f, x0, steps):
    """Central-difference Jacobian of ``f`` at ``x0``."""
    cols = []
    for i, h in enumerate(steps):
        dx = np.zeros(len(x0))
        dx[i] = h
        cols.append((f(x0 + dx) - f(x0 - dx)) / (2 * h))
    return np.column_stack(cols)


LON, LAT = [0, 2, 4, 7], [1, 3, 5, 6]  # (u, w, q, theta) and (v, p, r, phi)


def modes(a: np.ndarray) -> dict[str, complex]:
    """The five modes from the longitudinal and lateral blocks of a state matrix."""
    lon = np.linalg.eigvals(a[np.ix_(LON, LON)])
    lat = np.linalg.eigvals(a[np.ix_(LAT, LAT)])
    osc = sorted((z for z in lon if z.imag > 0), key=abs)
    assert len(osc) == 2, lon  # short period and phugoid, both oscillatory
    real = sorted((z for z in lat if abs(z.imag) < 1e-9), key=abs)
    dutch = [z for z in lat if z.imag > 1e-9]
    assert len(real) == 2 and len(dutch) == 1, lat
    return {
        "short period": osc[1],
        "phugoid": osc[0],
        "roll": real[1],
        "spiral": real[0],
        "dutch roll": dutch[0],
    }


def temperature_offset_k(rho_kgpm3: float, h_m: float) -> float:
    """The ISA temperature offset at ``h_m`` that gives the density ``rho_kgpm3``."""
    t = T0_K - LAPSE_K_PER_M * h_m
    p = P0_PA * (t / T0_K) ** (G0_MPS2 / (R_J_PER_KG_K * LAPSE_K_PER_M))
    return p / (R_J_PER_KG_K * rho_kgpm3) - t


@pytest.fixture(scope="module")
def source():
    x0, u0 = source_trim()
    a = jacobian(lambda x: source_derivatives(x, u0), x0, [1e-4] * 3 + [1e-5] * 3 + [1e-6] * 2)
    return {"x0": x0, "u0": u0, "modes": modes(a)}


@pytest.fixture(scope="module")
def jsbsim_trim():
    c = load_aircraft("aerosonde")
    offset = temperature_offset_k(SRC["rho"], ALT_M)
    for _ in range(3):  # JSBSim's atmosphere differs from the closed form by 0.2 %: iterate
        ac = JSBSimAircraft(
            c.model, DT_S, math.radians(47.0), math.radians(8.0), ALT_M, VA_MPS,
            math.radians(90.0), c.trim.mixture, 1, c.loading, trim_solver=c.trim.solver,
            temperature_offset_k=offset,
        )  # fmt: skip
        rho = ac.forces()["rho_kgpm3"]
        if abs(rho / SRC["rho"] - 1) < 1e-5:
            break
        t = offset + T0_K - LAPSE_K_PER_M * ALT_M
        offset += t * (rho / SRC["rho"] - 1)
        ac.close()
    yield ac
    ac.close()


def jsbsim_derivatives(ac: JSBSimAircraft, x) -> np.ndarray:
    """JSBSim's d/dt (u, v, w, p, q, r, phi, theta) at body state ``x`` (SI), the controls held.

    The state goes in through the initial condition (attitude first: JSBSim keeps the body
    velocity when the attitude changes), the trim status on (the actuators pass their command);
    the engine then runs with the motion held until the propeller has settled.
    """
    fdm, p = ac.fdm, PROPERTIES
    uu, v, w, pr, qr, rr, phi, th = (float(z) for z in x)
    fdm["ic/phi-rad"], fdm["ic/theta-rad"] = phi, th
    fdm["ic/u-fps"], fdm["ic/v-fps"], fdm["ic/w-fps"] = (z * FT_PER_M for z in (uu, v, w))
    fdm["ic/p-rad_sec"], fdm["ic/q-rad_sec"], fdm["ic/r-rad_sec"] = pr, qr, rr
    fdm.run_ic()
    ac._run_engine(SETTLE_S, DT_S)  # the motion held, as the trim settles the engine
    s = ac.read()
    assert abs(s.phi_rad - phi) < 1e-9 and abs(s.theta_rad - th) < 1e-9  # the state was held
    return np.array([
        fdm[p["udot_fps2"]] * M_PER_FT, fdm[p["vdot_fps2"]] * M_PER_FT,
        fdm[p["wdot_fps2"]] * M_PER_FT, fdm[p["pdot_rad_s2"]], fdm[p["qdot_rad_s2"]],
        fdm[p["rdot_rad_s2"]],
        pr + math.tan(th) * (qr * math.sin(phi) + rr * math.cos(phi)),
        qr * math.cos(phi) - rr * math.sin(phi),
    ])  # fmt: skip


@pytest.fixture(scope="module")
def jsbsim_modes(jsbsim_trim):
    ac = jsbsim_trim
    fdm = ac.fdm
    ac.write_controls(**ac.trim_controls)
    s = ac.read()
    va = s.airspeed_mps
    x0 = np.array([
        va * math.cos(s.alpha_rad) * math.cos(s.beta_rad), va * math.sin(s.beta_rad),
        va * math.sin(s.alpha_rad) * math.cos(s.beta_rad), s.p_rad_s, s.q_rad_s, s.r_rad_s,
        s.phi_rad, s.theta_rad,
    ])  # fmt: skip
    fdm.set_trim_status(True)
    try:
        a = jacobian(lambda x: jsbsim_derivatives(ac, x), x0, [1e-2] * 3 + [1e-3] * 3 + [1e-4] * 2)
    finally:
        fdm.set_trim_status(False)
    return modes(a)


def test_source_trim_is_level_flight_at_25_mps(source):
    de, da, dr, dt = source["u0"]
    assert 0 < dt < 1 and abs(de) < math.radians(25) and abs(da) < 0.01 and abs(dr) < 0.01


def test_trim_matches_the_source(source, jsbsim_trim):
    ac = jsbsim_trim
    f = ac.forces()
    assert abs(f["rho_kgpm3"] - SRC["rho"]) < 1e-4
    x0, (de, _, _, dt) = source["x0"], source["u0"]
    alpha_src = math.atan2(x0[2], x0[0])
    thrust_src = source_propulsion(VA_MPS, dt)[0]
    elevator_rad = ac.trim_controls["elevator"] * math.radians(25.0)  # the model's +-25 deg
    rows = [
        ("alpha (deg)", math.degrees(f["alpha_rad"]), math.degrees(alpha_src), TRIM_ALPHA_TOL_DEG),
        ("elevator (deg)", math.degrees(elevator_rad), math.degrees(de), TRIM_ELEVATOR_TOL_DEG),
        ("throttle", ac.trim_controls["throttle"], dt, TRIM_THROTTLE_TOL),
        ("thrust (N)", f["thrust_n"], thrust_src, TRIM_THRUST_TOL * thrust_src),
    ]
    bad = [r for r in rows if abs(r[1] - r[2]) > r[3]]
    table = "\n".join(f"{n:>15} JSBSim {a:9.4f} source {b:9.4f} tol {t:.4f}" for n, a, b, t in rows)
    assert not bad, "trim differs from the source:\n" + table


def test_modes_match_the_source(source, jsbsim_modes):
    rows, bad = [], []
    for name, (tol_wn, tol_zeta) in MODE_TOL.items():
        got, ref = jsbsim_modes[name], source["modes"][name]
        wn_got, wn_ref = abs(got), abs(ref)
        z_got, z_ref = -got.real / wn_got, -ref.real / wn_ref
        ok = abs(wn_got / wn_ref - 1) <= tol_wn and (
            tol_zeta is None or abs(z_got - z_ref) <= tol_zeta
        )
        if name == "spiral":
            ok = ok and np.sign(got.real) == np.sign(ref.real)
        rows.append(f"{name:>13}: JSBSim {got:.4f} source {ref:.4f}")
        if not ok:
            bad.append(name)
    assert not bad, f"modes differ from the source ({bad}):\n" + "\n".join(rows)


def test_the_model_flies_the_textbook_modes_stably(source, jsbsim_modes):
    # The source's Aerosonde at 25 m/s: every mode stable, the spiral barely.
    for name, lam in jsbsim_modes.items():
        assert lam.real < 0, (name, lam)


@pytest.mark.parametrize("bank_deg", [0.0, 30.0])
def test_newton_trim_is_jsbsims_trim_where_jsbsims_converges(bank_deg):
    # The c172p, which JSBSim's own trim solves: straight and in a 30 deg level turn. Both
    # start where asked: the Newton trim runs the engine with the position held in the inertial
    # frame, under which the Earth turns (79 m west per 0.25 s at 47 deg N, before the fix).
    c = load_aircraft("c172p")
    got, east_m = {}, {}
    for solver in ("jsbsim", "newton"):
        ac = JSBSimAircraft(
            c.model, DT_S, math.radians(47.0), math.radians(8.0), c.trim.altitude_m,
            c.trim.speed_mps, math.radians(90.0), c.trim.mixture, 1, c.loading,
            bank_rad=math.radians(bank_deg), trim_solver=solver,
        )  # fmt: skip
        s = ac.read()
        east_m[solver] = (s.lon_rad - math.radians(8.0)) * 6.371e6 * math.cos(s.lat_rad)
        got[solver] = (
            math.degrees(s.alpha_rad), math.degrees(s.beta_rad), ac.trim_controls["throttle"],
            ac.trim_controls["elevator"], s.v_enu_mps[2],
        )  # fmt: skip
        ac.close()
    tol = (0.01, 0.01, 0.002, 0.002, 0.01)  # deg, deg, throttle, elevator, climb m/s
    assert all(
        abs(a - b) <= t for a, b, t in zip(got["jsbsim"], got["newton"], tol, strict=True)
    ), got
    assert abs(east_m["newton"]) < 0.01 and abs(east_m["jsbsim"]) < 0.01, east_m


def test_validate_flies_it_beside_the_other_airframes():
    from wingman.validation.studies.validate import primary, validation_set

    full = validation_set(False, [], [])
    assert set(full.aircraft) == {"aerosonde", "c172p", "c172x", "J3Cub"}  # validate = true
    assert primary(full) == "c172p"  # the one-airframe studies stay on the c172p
    assert validation_set(True, [], []).aircraft == ("c172p",)
    assert validation_set(False, [], ["aerosonde"]).aircraft == ("aerosonde",)
