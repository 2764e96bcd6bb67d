"""The one place that knows JSBSim: property names, units, engine, trim, disturbances.

Every property name used anywhere is in :data:`PROPERTIES` (checked against the model's
property catalogue in a test: JSBSim silently creates a misspelled property on write). SI units
outside this module; feet, knots and degrees only here, through named constants.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from wingman.aircraft.config import LoadingSpec
from wingman.aircraft.earth import G0_MPS2, ApparentGravity
from wingman.aircraft.envelope import TrimFailureError

FT_PER_M = 1.0 / 0.3048
M_PER_FT = 0.3048
LBS_PER_KG = 2.2046226218
KG_PER_SLUG = 14.5939029372
N_PER_LBF = 4.4482216153
PA_PER_PSF = 47.8802589804
M2_PER_SQFT = 0.09290304
KGPM3_PER_SLUGFT3 = 515.378818
RANKINE_PER_KELVIN = 1.8
INTEGRATOR_NONE = 0  # JSBSim integrator type eNone: the state it integrates is held
TRIM_FULL = 1  # JSBSim trim mode tFull
TRIM_TURN = 5  # JSBSim trim mode tTurn: a level coordinated turn at the IC's bank
GUST_FRAME_LOCAL = 3  # cosine-gust frame: local NED
TURBULENCE_TYPES = {"milspec": 3, "tustin": 4}
INNER_LOOPS_XML = Path(__file__).with_name("inner_loops.xml")  # JSBSim system, see that file
MODELS_DIR = Path(__file__).with_name("models")  # JSBSim models written by this project
INNER_LOOP_PARAM = "wingman/param/"  # prefix of the system's parameters
SPIN_UP_S = 2.0  # Newton trim: the engine first runs this long at the model's step, motion held
SETTLE_S = 0.25  # and at every evaluation in chunks of this long until the thrust settles ...
SETTLE_TOL_LBS = 1e-6  # ... changing by less than this over a chunk ...
SETTLE_MAX_S = 30.0  # ... or this long (a piston engine settles in seconds, an electric motor
# in tenths of a second)
TRIM_SOLVERS = ("jsbsim", "newton")
# Newton trim: JSBSim's tolerances (FGTrim: 1e-3 ft/s^2 on udot, vdot, wdot, 1e-4 rad/s^2 on
# pdot, qdot, rdot), finite-difference step, iterations
NEWTON_TOL = (1e-3, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4)
NEWTON_STEP = 1e-5
NEWTON_ITERATIONS = 40
MOTION_INTEGRATORS = (
    "integrator_rate_rot",
    "integrator_rate_trans",
    "integrator_pos_rot",
    "integrator_pos_trans",
)

PROPERTIES = {
    "lat_rad": "position/lat-geod-rad",
    "lon_rad": "position/long-gc-rad",
    "alt_ft": "position/geod-alt-ft",
    "agl_ft": "position/h-agl-ft",
    "v_north_fps": "velocities/v-north-fps",
    "v_east_fps": "velocities/v-east-fps",
    "v_down_fps": "velocities/v-down-fps",
    "vt_fps": "velocities/vt-fps",
    "phi_rad": "attitude/phi-rad",
    "theta_rad": "attitude/theta-rad",
    "psi_rad": "attitude/psi-rad",
    "p_rad_s": "velocities/p-rad_sec",
    "q_rad_s": "velocities/q-rad_sec",
    "r_rad_s": "velocities/r-rad_sec",
    "alpha_rad": "aero/alpha-rad",
    "beta_rad": "aero/beta-rad",
    "nx": "accelerations/Nx",
    "ny": "accelerations/Ny",
    "nz": "accelerations/Nz",
    "aileron": "fcs/aileron-cmd-norm",
    "elevator": "fcs/elevator-cmd-norm",
    "rudder": "fcs/rudder-cmd-norm",
    "throttle": "fcs/throttle-cmd-norm",
    # surface deflections in radians: every model's FCS writes these (the c172x's writes no
    # fcs/*-pos-norm, which stayed 0 in its logs)
    "elevator_pos_rad": "fcs/elevator-pos-rad",
    "aileron_pos_rad": "fcs/left-aileron-pos-rad",
    "rudder_pos_rad": "fcs/rudder-pos-rad",
    "mixture": "fcs/mixture-cmd-norm",
    "pitch_trim": "fcs/pitch-trim-cmd-norm",
    "engine_running": "propulsion/set-running",
    "vc_fps": "velocities/vc-fps",
    "ic_lat_deg": "ic/lat-geod-deg",
    "ic_lon_deg": "ic/long-gc-deg",
    "ic_alt_ft": "ic/h-sl-ft",
    "ic_vt_fps": "ic/vt-fps",
    "ic_psi_deg": "ic/psi-true-deg",
    "ic_gamma_deg": "ic/gamma-deg",
    "ic_phi_deg": "ic/phi-deg",
    "ic_alpha_deg": "ic/alpha-deg",
    "ic_beta_deg": "ic/beta-deg",
    "alphadot_rad_s": "aero/alphadot-rad_sec",
    "ic_vn_fps": "ic/vn-fps",
    "ic_ve_fps": "ic/ve-fps",
    "ic_vd_fps": "ic/vd-fps",
    "ic_wind_fps": "ic/vw-mag-fps",
    "ic_wind_dir_deg": "ic/vw-dir-deg",  # the direction the air moves to (JSBSim's psiw)
    "gust_startup_s": "atmosphere/cosine-gust/startup-duration-sec",
    "gust_steady_s": "atmosphere/cosine-gust/steady-duration-sec",
    "gust_end_s": "atmosphere/cosine-gust/end-duration-sec",
    "gust_magnitude_fps": "atmosphere/cosine-gust/magnitude-ft_sec",
    "gust_frame": "atmosphere/cosine-gust/frame",
    "gust_x_fps": "atmosphere/cosine-gust/X-velocity-ft_sec",
    "gust_y_fps": "atmosphere/cosine-gust/Y-velocity-ft_sec",
    "gust_z_fps": "atmosphere/cosine-gust/Z-velocity-ft_sec",
    "gust_start": "atmosphere/cosine-gust/start",
    "turb_type": "atmosphere/turb-type",
    "turb_wind_20ft_fps": "atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps",
    "turb_severity": "atmosphere/turbulence/milspec/severity",
    "random_seed": "simulation/randomseed",
    "distance_from_start_m": "position/distance-from-start-mag-mt",
    "gravity_fps2": "accelerations/gravity-ft_sec2",
    "wind_north_fps": "atmosphere/total-wind-north-fps",
    "wind_east_fps": "atmosphere/total-wind-east-fps",
    "wind_down_fps": "atmosphere/total-wind-down-fps",
    "steady_wind_north_fps": "atmosphere/wind-north-fps",
    "steady_wind_east_fps": "atmosphere/wind-east-fps",
    "steady_wind_down_fps": "atmosphere/wind-down-fps",
    "ground_speed_fps": "velocities/vg-fps",  # with gamma_rad: inner_loops.xml's v (wind axes)
    "ground_track_rad": "flight-path/psi-gt-rad",
    "loops_go": "wingman/go",
    "loops_u_east_mps2": "wingman/u-east-mps2",
    "loops_u_north_mps2": "wingman/u-north-mps2",
    "loops_u_up_mps2": "wingman/u-up-mps2",
    "loops_clipped": "wingman/clipped",
    "loops_clip_mps2": "wingman/clip-mps2",
    "loops_f_east_mps2": "wingman/f-east-mps2",
    "loops_f_north_mps2": "wingman/f-north-mps2",
    "loops_f_up_mps2": "wingman/f-up-mps2",
    "thrust_x_lbs": "forces/fbx-prop-lbs",
    "drag_lbs": "forces/fwx-aero-lbs",
    "lift_lbs": "forces/fwz-aero-lbs",
    "qbar_psf": "aero/qbar-psf",
    "wing_area_sqft": "metrics/Sw-sqft",
    "mass_slugs": "inertia/mass-slugs",
    "cg_x_in": "inertia/cg-x-in",
    "rho_slugs_ft3": "atmosphere/rho-slugs_ft3",
    "gamma_rad": "flight-path/gamma-rad",
    "propeller_rpm": "propulsion/engine/propeller-rpm",
    "temperature_offset_r": "atmosphere/delta-T",
    "ic_alpha_rad": "ic/alpha-rad",
    "ic_beta_rad": "ic/beta-rad",
    "ic_phi_rad": "ic/phi-rad",
    "ic_theta_rad": "ic/theta-rad",
    "ic_gamma_rad": "ic/gamma-rad",
    "ic_p_rad_s": "ic/p-rad_sec",
    "ic_q_rad_s": "ic/q-rad_sec",
    "ic_r_rad_s": "ic/r-rad_sec",
    "udot_fps2": "accelerations/udot-ft_sec2",
    "vdot_fps2": "accelerations/vdot-ft_sec2",
    "wdot_fps2": "accelerations/wdot-ft_sec2",
    "pdot_rad_s2": "accelerations/pdot-rad_sec2",
    "qdot_rad_s2": "accelerations/qdot-rad_sec2",
    "rdot_rad_s2": "accelerations/rdot-rad_sec2",
    "integrator_rate_rot": "simulation/integrator/rate/rotational",
    "integrator_rate_trans": "simulation/integrator/rate/translational",
    "integrator_pos_rot": "simulation/integrator/position/rotational",
    "integrator_pos_trans": "simulation/integrator/position/translational",
    "loops_a_t_c_mps2": "wingman/a-t-c-mps2",
    "loops_a_t_meas_mps2": "wingman/a-t-meas-mps2",
    "loops_n_cmd": "wingman/n-cmd",
    "loops_n_c": "wingman/n-c",
    "loops_phi_c_rad": "wingman/phi-c-rad",
    "turb_east_fps": "atmosphere/turb-east-fps",
    "turb_north_fps": "atmosphere/turb-north-fps",
    "turb_down_fps": "atmosphere/turb-down-fps",
    "loops_phi_cmd_rad": "wingman/phi-cmd-rad",
}

READ_KEYS = (
    "lat_rad",
    "lon_rad",
    "alt_ft",
    "agl_ft",
    "v_north_fps",
    "v_east_fps",
    "v_down_fps",
    "vt_fps",
    "phi_rad",
    "theta_rad",
    "psi_rad",
    "p_rad_s",
    "q_rad_s",
    "r_rad_s",
    "alpha_rad",
    "beta_rad",
    "nx",
    "ny",
    "nz",
    "wind_north_fps",
    "wind_east_fps",
    "wind_down_fps",
    "vc_fps",
    "gravity_fps2",
    "qbar_psf",
    "alphadot_rad_s",
)

# position, velocity, airspeed, alpha, load factor, bank, calibrated airspeed, the wing's lift
SAMPLE_KEYS = (*READ_KEYS[:8], "alpha_rad", "nz", "phi_rad", "vc_fps", "lift_lbs")
STEADY_WIND_KEYS = ("steady_wind_east_fps", "steady_wind_north_fps", "steady_wind_down_fps")
REPORT_KEYS = (  # what the inner-loop system did over the last period, and the air data
    "loops_f_east_mps2",
    "loops_f_north_mps2",
    "loops_f_up_mps2",
    "loops_clipped",
    "loops_clip_mps2",
    "throttle",
    "elevator_pos_rad",
    "aileron_pos_rad",
    "rudder_pos_rad",
    "loops_a_t_c_mps2",
    "loops_n_c",
    "loops_phi_c_rad",
    "beta_rad",
    "theta_rad",
    "turb_east_fps",
    "turb_north_fps",
    "turb_down_fps",
    "wind_east_fps",
    "wind_north_fps",
    "wind_down_fps",
    "steady_wind_east_fps",
    "steady_wind_north_fps",
    "steady_wind_down_fps",
)
COMMAND_KEYS = ("loops_u_east_mps2", "loops_u_north_mps2", "loops_u_up_mps2", "loops_go")


def pointmass_weight_property(i: int) -> str:
    """JSBSim's weight property of the model's point mass ``i`` (lbs)."""
    return "inertia/pointmass-weight-lbs" + (f"[{i}]" if i else "")


def tank_contents_property(i: int) -> str:
    """JSBSim's contents property of the model's tank ``i`` (lbs)."""
    return "propulsion/tank" + (f"[{i}]" if i else "") + "/contents-lbs"


@contextlib.contextmanager
def _quiet():
    """Silence JSBSim's C++ output (trim messages go to the process's stdout)."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    saved = os.dup(1)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def model_folder(model: str, root: str | os.PathLike | None = None) -> Path:
    """The folder of a JSBSim aircraft model, this project's or the JSBSim wheel's.

    This project's (``aircraft/models/NAME``) where it has one, else ``ROOT/aircraft/NAME``;
    either holds ``NAME.xml`` and the ``Engines`` (and ``Systems``) folders JSBSim looks in.
    """
    own = MODELS_DIR / model
    if (own / f"{model}.xml").is_file():
        return own
    if root is None:
        import jsbsim

        root = jsbsim.get_default_root_dir()
    return Path(root) / "aircraft" / model


# a top-level <output name=... type=...> block or <output file=.../>; a component's <output>
# (no attributes) is a property name and stays
OUTPUT_DIRECTIVE = re.compile(r"<output\s[^>]*/>|<output\s[^>]*>.*?</output>", re.DOTALL)


def _with_inner_loops(root: str, model: str, work_dir: str) -> str:
    """An aircraft directory under ``work_dir`` holding ``model`` with the Wingman inner loops.

    The model's own files (:func:`model_folder`: the project's or the wheel's) are linked, not
    copied; its main XML gets the system of ``inner_loops.xml`` (idle until ``wingman/go`` is
    set) and loses its own output directives (the c172x's CSV file at 10 Hz and two sockets
    cost 44 % of its ``run()``; with no output path set, JSBSim would write the file into the
    wheel's folder). Returns the new aircraft path, JSBSim's aircraft path for this FDM.
    """
    src = str(model_folder(model, root))
    main = os.path.join(src, model + ".xml")
    if not os.path.isfile(main):
        raise ValueError(f"JSBSim has no aircraft model {model!r}")
    dst = os.path.join(work_dir, "aircraft", model)
    os.makedirs(dst)
    for entry in os.listdir(src):
        if entry != model + ".xml":
            os.symlink(os.path.join(src, entry), os.path.join(dst, entry))
    with open(main, encoding="utf-8") as f:
        text = OUTPUT_DIRECTIVE.sub("", f.read())
    system = INNER_LOOPS_XML.read_text(encoding="utf-8")
    system = system[system.index("<system") :]
    at = text.index("<flight_control")
    with open(os.path.join(dst, model + ".xml"), "w", encoding="utf-8") as f:
        f.write(text[:at] + system + "\n" + text[at:])
    return os.path.join(work_dir, "aircraft")


def new_fdm(model: str, dt_s: float):
    """One silenced ``FGFDMExec`` with the inner-loop system and no output of its own.

    The aircraft folder JSBSim loads from (:func:`_with_inner_loops`) lives only while the model
    loads, so a killed process leaves nothing behind.
    """
    os.environ["JSBSIM_DEBUG"] = "0"
    import jsbsim

    jsbsim.FGJSBBase().debug_lvl = 0
    root = jsbsim.get_default_root_dir()
    with tempfile.TemporaryDirectory(prefix="wingman-jsbsim-") as work_dir, _quiet():
        fdm = jsbsim.FGFDMExec(root)
        fdm.set_debug_level(0)
        fdm.set_aircraft_path(_with_inner_loops(root, model, work_dir))
        fdm.set_engine_path(os.path.join(root, "engine"))
        fdm.set_systems_path(os.path.join(root, "systems"))
        if not fdm.load_model(model):
            raise ValueError(f"JSBSim has no aircraft model {model!r}")
    fdm.set_dt(dt_s)
    return fdm


def jsbsim_version() -> str:
    """Version of the installed JSBSim wheel."""
    import jsbsim

    return jsbsim.__version__


@dataclass
class AircraftState:
    """Measured state of one aircraft, SI units, ENU frame (set by :meth:`JSBSimAircraft.read`).

    ``wind_enu_mps`` is JSBSim's total wind at the aircraft (steady + gust + turbulence) and
    ``v_air_enu_mps = v_enu_mps - wind_enu_mps`` the air-relative velocity, whose wind axes the
    Appendix A inversion uses (:mod:`aircraft.inversion`): what the aircraft's air data give
    (``|v_air_enu_mps|`` is JSBSim's true airspeed ``velocities/vt-fps``, ``cas_mps`` its
    calibrated airspeed). ``gravitation_mps2`` is JSBSim's gravitation at the aircraft.
    """

    lat_rad: float = 0.0
    lon_rad: float = 0.0
    alt_m: float = 0.0
    agl_m: float = 0.0
    v_enu_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    airspeed_mps: float = 0.0
    cas_mps: float = 0.0
    gravitation_mps2: float = 0.0
    phi_rad: float = 0.0
    theta_rad: float = 0.0
    psi_rad: float = 0.0
    p_rad_s: float = 0.0
    q_rad_s: float = 0.0
    r_rad_s: float = 0.0
    alpha_rad: float = 0.0
    alphadot_rad_s: float = 0.0
    beta_rad: float = 0.0
    qbar_pa: float = 0.0
    load_factor: float = 1.0
    specific_force_enu_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wind_enu_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    v_air_enu_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)


class JSBSimAircraft:
    """One aircraft in its own ``FGFDMExec``, loaded, started, trimmed and ready to fly.

    Parameters
    ----------
    model : str
        JSBSim model name (``c172p``, ...).
    dt_s : float
        JSBSim integration step.
    lat_rad, lon_rad, alt_m : float
        Initial geodetic position (WGS84, height in m).
    speed_mps : float
        Initial true airspeed.
    heading_rad : float
        Initial true heading (from north, clockwise): the azimuth of the air-relative velocity.
    mixture : float
        Mixture command (lean at altitude: piston engines lose power on full rich).
    seed : int
        JSBSim random seed (turbulence).
    loading : LoadingSpec, optional
        Point-mass weights and tank contents (the model's own where empty).
    gamma_rad : float, optional
        Flight-path angle of the trim (0: level; positive climbs): JSBSim's full trim holds
        ``ic/gamma-deg`` and solves throttle, pitch and alpha for it.
    wind_enu_mps : sequence of float, optional
        Steady horizontal wind at the start (ENU, where the air moves to): the aircraft is
        trimmed in it, at ``speed_mps`` through the air on ``heading_rad``, so that its ground
        velocity is the air-relative velocity plus the wind.
    bank_rad : float, optional
        Bank of a level coordinated turn (JSBSim's ``tTurn`` trim); 0: straight flight.
    trim_solver : {"jsbsim", "newton"}, optional
        ``jsbsim``: JSBSim's trim (``FGTrim``, each acceleration paired with one control and
        solved in turn). ``newton``: the same accelerations and controls solved together by
        Newton's method on JSBSim's own derivatives (:meth:`_newton_trim`), for a model whose
        cross-coupled controls make the paired solution diverge (the Aerosonde's rudder rolls
        more than its ailerons do).
    temperature_offset_k : float, optional
        Offset of the atmosphere's temperature from the ISA at every height (JSBSim's
        ``atmosphere/delta-T``): a hot or cold day, or a source's stated density.
    """

    def __init__(
        self,
        model: str,
        dt_s: float,
        lat_rad: float,
        lon_rad: float,
        alt_m: float,
        speed_mps: float,
        heading_rad: float,
        mixture: float,
        seed: int,
        loading: LoadingSpec | None = None,
        gamma_rad: float = 0.0,
        wind_enu_mps=(0.0, 0.0, 0.0),
        bank_rad: float = 0.0,
        trim_solver: str = "jsbsim",
        temperature_offset_k: float = 0.0,
    ) -> None:
        if trim_solver not in TRIM_SOLVERS:
            raise ValueError(f"trim_solver must be one of {TRIM_SOLVERS}, got {trim_solver!r}")
        self.model = model
        self.fdm = new_fdm(model, dt_s)
        pm = self.fdm.get_property_manager()
        self._nodes = {k: pm.get_node(PROPERTIES[k], False) for k in READ_KEYS}
        self._w = {
            k: pm.get_node(PROPERTIES[k], True)
            for k in ("aileron", "elevator", "rudder", "throttle")
        }
        node = self._node
        self._sample = tuple(node(k).get_double_value for k in SAMPLE_KEYS)
        self._report = tuple(node(k).get_double_value for k in REPORT_KEYS)
        # whether the inner-loop system's envelope clipped its last command (1.0 or 0.0)
        self.clipped = node("loops_clipped").get_double_value
        self._command = tuple(node(k).set_double_value for k in COMMAND_KEYS)
        self._steady_wind = tuple(node(k).set_double_value for k in STEADY_WIND_KEYS)
        fdm = self.fdm
        fdm[PROPERTIES["random_seed"]] = seed
        if temperature_offset_k:
            fdm[PROPERTIES["temperature_offset_r"]] = temperature_offset_k * RANKINE_PER_KELVIN
        if loading is not None:
            self._load(loading)
        fdm[PROPERTIES["ic_lat_deg"]] = math.degrees(lat_rad)
        fdm[PROPERTIES["ic_lon_deg"]] = math.degrees(lon_rad)
        fdm[PROPERTIES["ic_alt_ft"]] = alt_m * FT_PER_M
        fdm[PROPERTIES["ic_psi_deg"]] = math.degrees(heading_rad)
        fdm[PROPERTIES["ic_vt_fps"]] = speed_mps * FT_PER_M
        fdm[PROPERTIES["ic_gamma_deg"]] = math.degrees(gamma_rad)
        if bank_rad:
            fdm[PROPERTIES["ic_phi_deg"]] = math.degrees(bank_rad)
        we, wn = float(wind_enu_mps[0]), float(wind_enu_mps[1])
        if we or wn:
            # The IC's wind setters keep the ground velocity and change the airspeed: set the
            # ground velocity (air + wind) first, then the wind (JSBSim's FGInitialCondition).
            va = speed_mps * math.cos(gamma_rad)
            fdm[PROPERTIES["ic_vn_fps"]] = (va * math.cos(heading_rad) + wn) * FT_PER_M
            fdm[PROPERTIES["ic_ve_fps"]] = (va * math.sin(heading_rad) + we) * FT_PER_M
            fdm[PROPERTIES["ic_vd_fps"]] = -speed_mps * math.sin(gamma_rad) * FT_PER_M
            fdm[PROPERTIES["ic_wind_fps"]] = math.hypot(we, wn) * FT_PER_M
            fdm[PROPERTIES["ic_wind_dir_deg"]] = math.degrees(math.atan2(we, wn))
        with _quiet():
            fdm.run_ic()
        fdm[PROPERTIES["engine_running"]] = -1
        fdm[PROPERTIES["mixture"]] = mixture
        fdm[PROPERTIES["throttle"]] = 0.7
        with _quiet():
            fdm.run()
            try:
                if trim_solver == "newton":
                    self._newton_trim(bank_rad, dt_s)
                else:
                    fdm.do_trim(TRIM_TURN if bank_rad else TRIM_FULL)
            except Exception as exc:  # JSBSim raises its own TrimFailureError type
                self.fdm = None
                raise TrimFailureError(model, alt_m, speed_mps, str(exc)) from None
        self.trim_controls = {
            k: float(fdm[PROPERTIES[k]]) for k in ("aileron", "elevator", "rudder", "throttle")
        }
        self.trim_controls["elevator"] += float(fdm[PROPERTIES["pitch_trim"]])
        fdm[PROPERTIES["pitch_trim"]] = 0.0
        self.gravitation_mps2 = float(fdm[PROPERTIES["gravity_fps2"]]) * M_PER_FT
        self.gravity = ApparentGravity.at_point(lat_rad, lon_rad, alt_m)
        self.mass_kg = float(fdm[PROPERTIES["mass_slugs"]]) * KG_PER_SLUG
        self.state = AircraftState()
        self.read()

    def _newton_trim(self, bank_rad: float, dt_s: float) -> None:
        """Trim by Newton's method: the six body accelerations to zero, all controls at once.

        The unknowns are JSBSim's trim controls: alpha, throttle, the pitch trim, aileron,
        rudder and, straight (``bank_rad == 0``), the bank with no sideslip (JSBSim's ``tFull``)
        or, in a level turn at ``bank_rad``, the sideslip with the turn's body rates
        ``psi_dot = g tan(phi) / V`` (JSBSim's ``tTurn``), reached from the straight trim in
        steps of at most 10 deg of bank. Each evaluation is JSBSim's own: the initial condition
        re-run with the trim status on (actuators pass their command), then the engine run
        with the motion held until its thrust has settled (:meth:`_settle_engine`), the
        accelerations those of
        its last frame. The Jacobian is a forward difference;
        steps stay within the controls' ranges, with a backtracking line search. The tolerances
        are JSBSim's (:data:`NEWTON_TOL`).

        Raises
        ------
        RuntimeError
            When the accelerations are not within the tolerances after
            :data:`NEWTON_ITERATIONS` steps.
        """
        fdm, p = self.fdm, PROPERTIES
        acc = ("udot_fps2", "vdot_fps2", "wdot_fps2", "pdot_rad_s2", "qdot_rad_s2", "rdot_rad_s2")
        tol = np.array(NEWTON_TOL)
        alpha_lo, alpha_hi = fdm["aero/alpha-min-rad"], fdm["aero/alpha-max-rad"]
        gamma = fdm[p["ic_gamma_rad"]]
        lo = np.array([alpha_lo, -0.5, 0.0, -1.0, -1.0, -1.0])
        hi = np.array([alpha_hi, 0.5, 1.0, 1.0, 1.0, 1.0])

        def residual(keys, x, phi):
            if phi:
                fdm[p["ic_phi_rad"]] = phi  # first: alpha and beta then keep the path level
            for k, v in zip(keys, x, strict=True):
                fdm[p[k]] = float(v)
            fdm[p["ic_gamma_rad"]] = gamma  # the attitude setters may move the path angle
            if phi:
                psi_dot = fdm[p["gravity_fps2"]] * math.tan(phi) / fdm[p["ic_vt_fps"]]
                th = fdm[p["ic_theta_rad"]]
                fdm[p["ic_p_rad_s"]] = -psi_dot * math.sin(th)
                fdm[p["ic_q_rad_s"]] = psi_dot * math.sin(phi) * math.cos(th)
                fdm[p["ic_r_rad_s"]] = psi_dot * math.cos(phi) * math.cos(th)
            fdm.run_ic()
            self._settle_engine(dt_s)
            return np.array([fdm[p[k]] for k in acc]) / tol

        def solve(keys, x, phi):
            r = residual(keys, x, phi)
            for _ in range(NEWTON_ITERATIONS):
                if np.max(np.abs(r)) < 1.0:
                    return x
                jac = np.empty((6, 6))
                for j in range(6):
                    dx = np.zeros(6)
                    dx[j] = NEWTON_STEP if x[j] + NEWTON_STEP <= hi[j] else -NEWTON_STEP
                    jac[:, j] = (residual(keys, x + dx, phi) - r) / dx[j]
                step = np.linalg.lstsq(jac, -r, rcond=None)[0]
                for scale in (1.0, 0.5, 0.25, 0.125, 0.0625):  # backtracking line search
                    x_new = np.clip(x + scale * step, lo, hi)
                    r_new = residual(keys, x_new, phi)
                    if np.linalg.norm(r_new) < np.linalg.norm(r):
                        break
                x, r = x_new, r_new
            if np.max(np.abs(r)) >= 1.0:
                raise RuntimeError(
                    "Newton trim failed: accelerations / tolerances "
                    + ", ".join(f"{k} {v:.3g}" for k, v in zip(acc, r, strict=True))
                )
            return x

        straight = ("ic_alpha_rad", "ic_phi_rad", "throttle", "pitch_trim", "aileron", "rudder")
        turning = ("ic_alpha_rad", "ic_beta_rad", "throttle", "pitch_trim", "aileron", "rudder")
        keys, phi, x = straight, 0.0, np.zeros(6)
        fdm.set_trim_status(True)
        try:
            self._run_engine(SPIN_UP_S, dt_s)
            fdm[p["ic_phi_rad"]] = 0.0
            fdm[p["ic_beta_rad"]] = 0.0
            alpha0 = float(np.clip(fdm[p["ic_alpha_rad"]], alpha_lo, alpha_hi))
            x = solve(straight, np.array([alpha0, 0.0, fdm[p["throttle"]], 0, 0, 0]), 0.0)
            if bank_rad:
                keys, x[1] = turning, 0.0
                steps = math.ceil(abs(bank_rad) / math.radians(10.0))
                for k in range(1, steps + 1):
                    phi = bank_rad * k / steps
                    x = solve(keys, x, phi)
        finally:
            residual(keys, x, phi)
            fdm.set_trim_status(False)
        # the engine settled with the position held in the inertial frame, where the Earth
        # turned under it (at 47 deg N the ground moves 317 m/s: 79 m in a 0.25 s chunk):
        # start from the trimmed initial condition again, the engine as it settled
        with _quiet():
            fdm.run_ic()

    def _settle_engine(self, dt_s: float) -> None:
        """Run the engine, the motion held, until its thrust settles (:data:`SETTLE_TOL_LBS`)."""
        thrust = self.fdm.get_property_manager().get_node(PROPERTIES["thrust_x_lbs"], False)
        last = thrust.get_double_value()
        for _ in range(round(SETTLE_MAX_S / SETTLE_S)):
            self._run_engine(SETTLE_S, dt_s)
            now = thrust.get_double_value()
            if abs(now - last) < SETTLE_TOL_LBS:
                return
            last = now

    def _run_engine(self, seconds: float, dt_s: float) -> None:
        """Run the engine and FCS ``seconds`` at the model's step, the motion held.

        Position, velocity and attitude are not integrated (JSBSim's ``eNone`` integrators);
        the propeller's speed is. How the Newton trim brings the engine to its steady state:
        JSBSim's own search (``FGPropulsion::GetSteadyState``) marches in 0.5 s steps, which a
        stiff electric motor does not survive.
        """
        fdm = self.fdm
        saved = {k: fdm[PROPERTIES[k]] for k in MOTION_INTEGRATORS}
        for k in MOTION_INTEGRATORS:
            fdm[PROPERTIES[k]] = INTEGRATOR_NONE
        for _ in range(round(seconds / dt_s)):
            fdm.run()
        for k, v in saved.items():
            fdm[PROPERTIES[k]] = v

    def _load(self, loading: LoadingSpec) -> None:
        """Point-mass weights and tank contents of a :class:`LoadingSpec` (before the IC)."""
        pm = self.fdm.get_property_manager()
        for name, values in (
            (pointmass_weight_property, loading.payload_kg),
            (tank_contents_property, loading.fuel_kg),
        ):
            for i, kg in enumerate(values):
                node = pm.get_node(name(i), False)
                if node is None:
                    raise ValueError(f"{self.model} has no property {name(i)!r} ([loading])")
                node.set_double_value(kg * LBS_PER_KG)

    def read(self) -> AircraftState:
        """Read the measured state (SI, ENU velocity and specific force)."""
        n = self._nodes
        s = self.state
        s.lat_rad, s.lon_rad = n["lat_rad"].get_double_value(), n["lon_rad"].get_double_value()
        s.alt_m = n["alt_ft"].get_double_value() * M_PER_FT
        s.agl_m = n["agl_ft"].get_double_value() * M_PER_FT
        vn = n["v_north_fps"].get_double_value() * M_PER_FT
        ve = n["v_east_fps"].get_double_value() * M_PER_FT
        vd = n["v_down_fps"].get_double_value() * M_PER_FT
        s.v_enu_mps = (ve, vn, -vd)
        wn = n["wind_north_fps"].get_double_value() * M_PER_FT
        we = n["wind_east_fps"].get_double_value() * M_PER_FT
        wd = n["wind_down_fps"].get_double_value() * M_PER_FT
        s.wind_enu_mps = (we, wn, -wd)
        s.v_air_enu_mps = (ve - we, vn - wn, wd - vd)
        s.airspeed_mps = n["vt_fps"].get_double_value() * M_PER_FT
        s.cas_mps = n["vc_fps"].get_double_value() * M_PER_FT
        s.gravitation_mps2 = n["gravity_fps2"].get_double_value() * M_PER_FT
        phi, th, psi = (n[k].get_double_value() for k in ("phi_rad", "theta_rad", "psi_rad"))
        s.phi_rad, s.theta_rad, s.psi_rad = phi, th, psi
        s.p_rad_s = n["p_rad_s"].get_double_value()
        s.q_rad_s = n["q_rad_s"].get_double_value()
        s.r_rad_s = n["r_rad_s"].get_double_value()
        s.alpha_rad = n["alpha_rad"].get_double_value()
        s.alphadot_rad_s = n["alphadot_rad_s"].get_double_value()
        s.qbar_pa = n["qbar_psf"].get_double_value() * PA_PER_PSF
        s.beta_rad = n["beta_rad"].get_double_value()
        nz = n["nz"].get_double_value()
        s.load_factor = nz
        # Specific force, body FRD = G0 (Nx, Ny, -Nz), rotated to NED then ENU.
        g = G0_MPS2
        fx, fy, fz = g * n["nx"].get_double_value(), g * n["ny"].get_double_value(), -g * nz
        cph, sph, cth, sth = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th)
        cps, sps = math.cos(psi), math.sin(psi)
        f_n = (
            cth * cps * fx + (sph * sth * cps - cph * sps) * fy + (cph * sth * cps + sph * sps) * fz
        )
        f_e = (
            cth * sps * fx + (sph * sth * sps + cph * cps) * fy + (cph * sth * sps - sph * cps) * fz
        )
        f_d = -sth * fx + sph * cth * fy + cph * cth * fz
        s.specific_force_enu_mps2 = (f_e, f_n, -f_d)
        return s

    def _node(self, key: str):
        node = self.fdm.get_property_manager().get_node(PROPERTIES[key], False)
        if node is None:
            raise KeyError(f"{self.model} has no property {PROPERTIES[key]!r}")
        return node

    def sample(self) -> tuple[float, ...]:
        """The values the plant needs every control period, SI units, ENU velocity.

        ``lat_rad, lon_rad, alt_m, agl_m, v_east, v_north, v_up (m/s), airspeed_mps, alpha_rad,
        load_factor, phi_rad, cas_mps, lift_n`` (read from :data:`SAMPLE_KEYS`): fewer reads
        than :meth:`read`, enough when the inner-loop system flies.
        """
        lat, lon, alt, agl, vn, ve, vd, vt, alpha, nz, phi, vc, lift = [g() for g in self._sample]
        m = M_PER_FT
        return (
            lat, lon, alt * m, agl * m, ve * m, vn * m, -vd * m, vt * m, alpha, nz, phi, vc * m,
            lift * N_PER_LBF,
        )  # fmt: skip

    def engage_inner_loops(self, params: dict[str, float]) -> None:
        """Set the parameters of the inner-loop system (``inner_loops.xml``).

        The system stays idle until :meth:`command`; a key it does not declare raises KeyError.
        """
        pm = self.fdm.get_property_manager()
        for key, value in params.items():
            node = pm.get_node(INNER_LOOP_PARAM + key, False)
            if node is None:
                raise KeyError(f"the inner-loop system has no parameter {key!r}")
            node.set_double_value(float(value))

    def command(self, u_east_mps2: float, u_north_mps2: float, u_up_mps2: float) -> None:
        """Acceleration command (ENU) for the inner-loop system, applied on the next frame.

        The system runs once, on the first frame of the next :meth:`run`, and holds its
        controls until the next command.
        """
        east, north, up, go = self._command
        east(u_east_mps2)
        north(u_north_mps2)
        up(u_up_mps2)
        go(1.0)

    def loop_report(self) -> list[float]:
        """What the inner-loop system did in its last run, in :data:`REPORT_KEYS` order.

        Measured specific force (ENU, m/s^2), whether and by how much the envelope clipped the
        command, the throttle command, the elevator, left aileron and rudder deflections (rad,
        JSBSim's signs), the clipped
        command (along-track specific force, load factor, bank), sideslip and pitch (rad), and
        the turbulence, total and steady wind (JSBSim's units: ft/s, NED).
        """
        return [get() for get in self._report]

    def write_controls(self, aileron: float, elevator: float, rudder: float, throttle: float):
        """Set the four normalised control commands."""
        w = self._w
        w["aileron"].set_double_value(aileron)
        w["elevator"].set_double_value(elevator)
        w["rudder"].set_double_value(rudder)
        w["throttle"].set_double_value(throttle)

    def run(self, steps: int) -> None:
        """Advance JSBSim ``steps`` integration steps."""
        run = self.fdm.run
        for _ in range(steps):
            run()

    def arm_gust(self, gust_enu_mps: np.ndarray, duration_s: float) -> None:
        """Configure JSBSim's 1-cosine gust (local frame), to be triggered by :meth:`start_gust`."""
        fdm = self.fdm
        mag = float(np.linalg.norm(gust_enu_mps))
        unit = np.asarray(gust_enu_mps, float) / mag
        fdm[PROPERTIES["gust_startup_s"]] = duration_s / 2
        fdm[PROPERTIES["gust_steady_s"]] = 0.0
        fdm[PROPERTIES["gust_end_s"]] = duration_s / 2
        fdm[PROPERTIES["gust_magnitude_fps"]] = mag * FT_PER_M
        fdm[PROPERTIES["gust_frame"]] = GUST_FRAME_LOCAL
        fdm[PROPERTIES["gust_x_fps"]] = unit[1]  # north
        fdm[PROPERTIES["gust_y_fps"]] = unit[0]  # east
        fdm[PROPERTIES["gust_z_fps"]] = -unit[2]  # down

    def start_gust(self) -> None:
        """Trigger the armed 1-cosine gust now."""
        self.fdm[PROPERTIES["gust_start"]] = 1

    def set_turbulence(self, kind: str, severity: int, wind_20ft_mps: float) -> None:
        """Dryden turbulence through JSBSim (``milspec`` or ``tustin``) at a severity index."""
        fdm = self.fdm
        fdm[PROPERTIES["turb_type"]] = TURBULENCE_TYPES[kind]
        fdm[PROPERTIES["turb_severity"]] = severity
        fdm[PROPERTIES["turb_wind_20ft_fps"]] = wind_20ft_mps * FT_PER_M

    def wind_enu_mps(self) -> tuple[float, float, float]:
        """Total wind (steady + gust + turbulence) at the aircraft, ENU, m/s."""
        f = self.fdm
        return (
            f[PROPERTIES["wind_east_fps"]] * M_PER_FT,
            f[PROPERTIES["wind_north_fps"]] * M_PER_FT,
            -f[PROPERTIES["wind_down_fps"]] * M_PER_FT,
        )

    def set_steady_wind(self, wind_enu_mps) -> None:
        """Set JSBSim's steady wind (``atmosphere/wind-*-fps``, ENU in m/s, where the air goes).

        Gust and turbulence add to it in the total wind (:meth:`wind_enu_mps`). Through property
        nodes looked up once: a wind profile sets it every control period.
        """
        east, north, down = self._steady_wind
        east(wind_enu_mps[0] * FT_PER_M)
        north(wind_enu_mps[1] * FT_PER_M)
        down(-wind_enu_mps[2] * FT_PER_M)

    def forces(self) -> dict[str, float]:
        """Propulsion and aerodynamic forces now, SI (for identification, not per step).

        ``thrust_n`` (propulsion force along body x), ``drag_n`` and ``lift_n`` (aerodynamic
        force in the wind axes, positive aft and up), ``qbar_pa``, ``alpha_rad``, ``gamma_rad``
        (flight-path angle), ``mass_kg``, ``wing_area_m2``, ``rho_kgpm3``, ``airspeed_mps`` and
        ``throttle``.
        """
        f, p = self.fdm, PROPERTIES
        return {
            "thrust_n": f[p["thrust_x_lbs"]] * N_PER_LBF,
            "drag_n": f[p["drag_lbs"]] * N_PER_LBF,
            "lift_n": f[p["lift_lbs"]] * N_PER_LBF,
            "qbar_pa": f[p["qbar_psf"]] * PA_PER_PSF,
            "alpha_rad": f[p["alpha_rad"]],
            "gamma_rad": f[p["gamma_rad"]],
            "mass_kg": f[p["mass_slugs"]] * KG_PER_SLUG,
            "wing_area_m2": f[p["wing_area_sqft"]] * M2_PER_SQFT,
            "rho_kgpm3": f[p["rho_slugs_ft3"]] * KGPM3_PER_SLUGFT3,
            "airspeed_mps": f[p["vt_fps"]] * M_PER_FT,
            "throttle": f[p["throttle"]],
        }

    def lift_coefficient_at(
        self, alpha_rad: float, speed_mps: float, gamma_rad: float
    ) -> tuple[float, float]:
        """Lift coefficient of JSBSim's aerodynamics at an angle of attack, the controls held.

        The aircraft is re-initialised (``run_ic``, no integration) at that alpha, true
        airspeed and flight-path angle (wings level, at its present position); the lift is
        ``forces/fwz-aero-lbs / (q S)``. The forces are not in balance there, so JSBSim's
        ``alpha_dot`` is not zero: its value comes back too (:func:`aircraft.identify
        .lift_curve` removes its share).
        """
        f, p = self.fdm, PROPERTIES
        f[p["ic_vt_fps"]] = speed_mps * FT_PER_M
        f[p["ic_alpha_deg"]] = math.degrees(alpha_rad)
        f[p["ic_beta_deg"]] = 0.0
        f[p["ic_gamma_deg"]] = math.degrees(gamma_rad)
        with _quiet():
            f.run_ic()
        cl = f[p["lift_lbs"]] / (f[p["qbar_psf"]] * f[p["wing_area_sqft"]])
        return cl, f[p["alphadot_rad_s"]]

    def place(self, altitude_m: float, speed_mps: float, alpha_rad: float) -> None:
        """Re-initialise at an altitude, true airspeed and angle of attack, level, wings level.

        The engine keeps running and the controls are kept (``run_ic``): with
        :meth:`hold_motion`, how the thrust map is measured at any speed and altitude.
        """
        f, p = self.fdm, PROPERTIES
        f[p["ic_alt_ft"]] = altitude_m * FT_PER_M
        f[p["ic_vt_fps"]] = speed_mps * FT_PER_M
        f[p["ic_alpha_deg"]] = math.degrees(alpha_rad)
        f[p["ic_beta_deg"]] = 0.0
        f[p["ic_gamma_deg"]] = 0.0
        with _quiet():
            f.run_ic()

    def hold_motion(self) -> None:
        """Stop integrating position, velocity and attitude; engine and FCS keep running.

        The airframe then stays at its current airspeed, alpha and altitude while the
        propeller settles: how the thrust map is measured at fixed speed.
        """
        for key in MOTION_INTEGRATORS:
            self.fdm[PROPERTIES[key]] = INTEGRATOR_NONE

    def loop_channels(self) -> tuple[float, float, float, float, float, float]:
        """Inner-loop channels now, commanded and measured (after the last frame).

        Along-track specific force (m/s^2), load factor (``Nz``) and bank (rad), each as
        ``(commanded, measured)``.
        """
        f, p = self.fdm, PROPERTIES
        return (
            f[p["loops_a_t_c_mps2"]],
            f[p["loops_a_t_meas_mps2"]],
            f[p["loops_n_cmd"]],
            f[p["nz"]],
            f[p["loops_phi_cmd_rad"]],
            f[p["phi_rad"]],
        )

    def close(self) -> None:
        """Release the FDM."""
        self.fdm = None
