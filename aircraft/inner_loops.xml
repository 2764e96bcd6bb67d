<?xml version="1.0"?>
<!--
  Wingman inner loops as a JSBSim system: the same computation as aircraft/inner_loops.py
  (InnerLoops.step), in C++ inside fdm.run(), so Python only writes the acceleration command.

  Inputs, written by Python every control period:
    wingman/u-east-mps2, wingman/u-north-mps2, wingman/u-up-mps2   commanded acceleration (ENU)
    wingman/go   set to 1 before the period's first frame; the channel runs once and clears it,
                 so the controls are computed on the first frame and held for the period.
  Parameters (wingman/param/...), written once after trim from the AircraftConfig.
  Outputs: fcs/aileron-cmd-norm, fcs/elevator-cmd-norm, fcs/rudder-cmd-norm,
  fcs/throttle-cmd-norm; wingman/clipped, wingman/clip-mps2 (what the envelope took off) and
  wingman/f-east-mps2, f-north, f-up (measured specific force, ENU) for the logs.

  Steps (see the Python module for the reasoning):
    1. Eq. A3 inverted in true wind axes, the path frame of the air-relative velocity
       v_a = v - w (w: atmosphere/total-wind-*), with the apparent gravity g_app of the
       rotating Earth: u (ENU, relative to the Earth) -> a_t, n (units of G0), phi.
    2. Envelope protection: a_t to the authority and a soft speed band, phi to the bank limit,
       n to the load band by priority: alpha and structure > speed (calibrated airspeed) >
       air-path climb/dive angle (with the speed priority of a total-energy controller).
    3. Lift vector integral on the measured specific force, then bank PD, load-factor PI with
       pitch damping and the alpha limiter, along-track feed-forward plus PI on throttle,
       sideslip P on rudder.
  Integrators are forward Euler over wingman/param/dt-s; a component that reads its own output
  property gets the value of the previous period. The channel runs after this frame's
  propagation and before its auxiliary computations: it sees this frame's attitude and the
  previous frame's flight-path angle, ground track, ground speed, alpha, beta, airspeed and
  Nx/Ny/Nz (what Python reads after fdm.run()), and the previous frame's total wind (stored by
  the air-data channel, which runs every frame). With integration suspended the two coincide,
  which is how the tests compare it with the Python loops.
-->
<system name="wingman-inner-loops">
  <property value="0">wingman/go</property>
  <property value="0">wingman/primed</property>
  <property value="0">wingman/alpha-prev-rad</property>
  <property value="0">wingman/wind-east-fps</property>
  <property value="0">wingman/wind-north-fps</property>
  <property value="0">wingman/wind-down-fps</property>
  <property value="0">wingman/u-east-mps2</property>
  <property value="0">wingman/u-north-mps2</property>
  <property value="0">wingman/u-up-mps2</property>
  <property value="0">wingman/param/a-t-max-mps2</property>
  <property value="0">wingman/param/a-t-min-mps2</property>
  <property value="0">wingman/param/alpha-max-rad</property>
  <property value="0">wingman/param/alpha-lift-gain-per-pa</property>
  <property value="0">wingman/param/alpha-lead-s</property>
  <property value="0">wingman/param/alpha-p</property>
  <property value="0">wingman/param/bank-max-rad</property>
  <property value="0">wingman/param/bank-p</property>
  <property value="0">wingman/param/climb-max-rad</property>
  <property value="0">wingman/param/dive-max-rad</property>
  <property value="0">wingman/param/dt-s</property>
  <property value="0">wingman/param/g-east-mps2</property>
  <property value="0">wingman/param/g-north-mps2</property>
  <property value="0">wingman/param/g-up-mps2</property>
  <property value="0">wingman/param/gravitation-mps2</property>
  <property value="0">wingman/param/omega-north-rad_s</property>
  <property value="0">wingman/param/omega-up-rad_s</property>
  <property value="0">wingman/param/lift-i</property>
  <property value="0">wingman/param/load-i</property>
  <property value="0">wingman/param/load-p</property>
  <property value="0">wingman/param/n-max</property>
  <property value="0">wingman/param/n-min</property>
  <property value="0">wingman/param/path-protection-per-rad</property>
  <property value="0">wingman/param/pitch-rate-d</property>
  <property value="0">wingman/param/roll-rate-d</property>
  <property value="0">wingman/param/sideslip-p</property>
  <property value="0">wingman/param/speed-max-mps</property>
  <property value="0">wingman/param/speed-min-mps</property>
  <property value="0">wingman/param/speed-pitch-protection-per-mps</property>
  <property value="0">wingman/param/speed-protection-per-s</property>
  <property value="0">wingman/param/thrust-ff</property>
  <property value="0">wingman/param/thrust-i</property>
  <property value="0">wingman/param/thrust-p</property>
  <property value="0">wingman/param/trim-aileron</property>
  <property value="0">wingman/param/trim-elevator</property>
  <property value="0">wingman/param/trim-rudder</property>
  <property value="0">wingman/param/trim-throttle</property>
  <channel name="wingman inner loops" execute="wingman/go">

    <!-- Path frame Xi of Eq. A3 in true wind axes: from the air-relative velocity
         v_a = v - w (ENU, ft/s), w the total wind (steady + gust + turbulence), both those Python
         reads after fdm.run(), the previous frame's (JSBSim's own air data of that frame): v
         rebuilt from the auxiliary ground speed, ground track and flight-path angle
         (v_east = vg sin psi_gt, v_north = vg cos psi_gt, v_up = vg tan gamma), w as stored by
         the air-data channel below in the previous frame. cg, sg = cos, sin gamma_a;
         cc, sc = cos, sin chi_a (azimuth from east) -->
    <fcs_function name="wingman/v-east-fps">
      <function>
        <product><p>velocities/vg-fps</p><sin><p>flight-path/psi-gt-rad</p></sin></product>
      </function>
    </fcs_function>
    <fcs_function name="wingman/v-north-fps">
      <function>
        <product><p>velocities/vg-fps</p><cos><p>flight-path/psi-gt-rad</p></cos></product>
      </function>
    </fcs_function>
    <fcs_function name="wingman/v-up-fps">
      <function>
        <product><p>velocities/vg-fps</p><tan><p>flight-path/gamma-rad</p></tan></product>
      </function>
    </fcs_function>
    <fcs_function name="wingman/va-east-fps">
      <function><difference><p>wingman/v-east-fps</p><p>wingman/wind-east-fps</p></difference></function>
    </fcs_function>
    <fcs_function name="wingman/va-north-fps">
      <function><difference><p>wingman/v-north-fps</p><p>wingman/wind-north-fps</p></difference></function>
    </fcs_function>
    <fcs_function name="wingman/va-up-fps">
      <function><sum><p>wingman/v-up-fps</p><p>wingman/wind-down-fps</p></sum></function>
    </fcs_function>
    <fcs_function name="wingman/va-horizontal-fps">
      <function>
        <sqrt>
          <sum>
            <product><p>wingman/va-east-fps</p><p>wingman/va-east-fps</p></product>
            <product><p>wingman/va-north-fps</p><p>wingman/va-north-fps</p></product>
          </sum>
        </sqrt>
      </function>
    </fcs_function>
    <fcs_function name="wingman/va-fps">
      <function>
        <sqrt>
          <sum>
            <product><p>wingman/va-horizontal-fps</p><p>wingman/va-horizontal-fps</p></product>
            <product><p>wingman/va-up-fps</p><p>wingman/va-up-fps</p></product>
          </sum>
        </sqrt>
      </function>
    </fcs_function>
    <fcs_function name="wingman/cg">
      <function><quotient><p>wingman/va-horizontal-fps</p><p>wingman/va-fps</p></quotient></function>
    </fcs_function>
    <fcs_function name="wingman/sg">
      <function><quotient><p>wingman/va-up-fps</p><p>wingman/va-fps</p></quotient></function>
    </fcs_function>
    <fcs_function name="wingman/cc">
      <function>
        <quotient><p>wingman/va-east-fps</p><p>wingman/va-horizontal-fps</p></quotient>
      </function>
    </fcs_function>
    <fcs_function name="wingman/sc">
      <function>
        <quotient><p>wingman/va-north-fps</p><p>wingman/va-horizontal-fps</p></quotient>
      </function>
    </fcs_function>
    <fcs_function name="wingman/gamma-air-rad">
      <function>
        <atan2><p>wingman/va-up-fps</p><p>wingman/va-horizontal-fps</p></atan2>
      </function>
    </fcs_function>
    <fcs_function name="wingman/cas-mps">
      <function><product><p>velocities/vc-fps</p><v>0.3048</v></product></function>
    </fcs_function>

    <!-- Apparent gravity of the rotating Earth (aircraft/earth.py, ApparentGravity.at):
         g_app = static + (0, 0, -(|G| now - |G| at trim)) - 2 Omega x v, Omega = (0, on, ou) in
         ENU, v the inertial velocity above (ft/s -> m/s); g-vert-mps2 = -g_app,up -->
    <fcs_function name="wingman/gapp-east-mps2">
      <function>
        <sum>
          <p>wingman/param/g-east-mps2</p>
          <product>
            <v>-0.6096</v>
            <difference>
              <product><p>wingman/param/omega-north-rad_s</p><p>wingman/v-up-fps</p></product>
              <product><p>wingman/param/omega-up-rad_s</p><p>wingman/v-north-fps</p></product>
            </difference>
          </product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="wingman/gapp-north-mps2">
      <function>
        <sum>
          <p>wingman/param/g-north-mps2</p>
          <product>
            <v>-0.6096</v><p>wingman/param/omega-up-rad_s</p><p>wingman/v-east-fps</p>
          </product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="wingman/gapp-up-mps2">
      <function>
        <sum>
          <p>wingman/param/g-up-mps2</p>
          <p>wingman/param/gravitation-mps2</p>
          <product><v>-0.3048</v><p>accelerations/gravity-ft_sec2</p></product>
          <product>
            <v>0.6096</v><p>wingman/param/omega-north-rad_s</p><p>wingman/v-east-fps</p>
          </product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="wingman/g-vert-mps2">
      <function><product><v>-1</v><p>wingman/gapp-up-mps2</p></product></function>
    </fcs_function>
    <fcs_function name="wingman/wx-mps2">
      <function><difference><p>wingman/u-east-mps2</p><p>wingman/gapp-east-mps2</p></difference></function>
    </fcs_function>
    <fcs_function name="wingman/wy-mps2">
      <function><difference><p>wingman/u-north-mps2</p><p>wingman/gapp-north-mps2</p></difference></function>
    </fcs_function>
    <fcs_function name="wingman/wz-mps2">
      <function><difference><p>wingman/u-up-mps2</p><p>wingman/gapp-up-mps2</p></difference></function>
    </fcs_function>

    <!-- 1. Inversion: w = Xi^T (u - g_app); a_t = w_t, n = |(w_l, w_n)| / G0, phi = atan2(-w_l, w_n) -->
    <fcs_function name="wingman/a-t-mps2">
      <function>
        <sum>
          <product><p>wingman/cg</p><p>wingman/cc</p><p>wingman/wx-mps2</p></product>
          <product><p>wingman/cg</p><p>wingman/sc</p><p>wingman/wy-mps2</p></product>
          <product><p>wingman/sg</p><p>wingman/wz-mps2</p></product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="wingman/w-l-mps2">
      <function>
        <difference>
          <product><p>wingman/cc</p><p>wingman/wy-mps2</p></product>
          <product><p>wingman/sc</p><p>wingman/wx-mps2</p></product>
        </difference>
      </function>
    </fcs_function>
    <fcs_function name="wingman/w-n-mps2">
      <function>
        <difference>
          <product><p>wingman/cg</p><p>wingman/wz-mps2</p></product>
          <product>
            <p>wingman/sg</p>
            <sum>
              <product><p>wingman/cc</p><p>wingman/wx-mps2</p></product>
              <product><p>wingman/sc</p><p>wingman/wy-mps2</p></product>
            </sum>
          </product>
        </difference>
      </function>
    </fcs_function>
    <fcs_function name="wingman/n">
      <function>
        <quotient>
          <sqrt>
            <sum>
              <product><p>wingman/w-l-mps2</p><p>wingman/w-l-mps2</p></product>
              <product><p>wingman/w-n-mps2</p><p>wingman/w-n-mps2</p></product>
            </sum>
          </sqrt>
          <v>9.80665</v>
        </quotient>
      </function>
    </fcs_function>
    <fcs_function name="wingman/phi-rad">
      <function>
        <atan2><product><v>-1</v><p>wingman/w-l-mps2</p></product><p>wingman/w-n-mps2</p></atan2>
      </function>
    </fcs_function>

    <!-- 2. Envelope protection; clip(x, lo, hi) = x < lo ? lo : (x > hi ? hi : x) as in Python -->
    <fcs_function name="wingman/a-t-lo-mps2">
      <function>
        <max>
          <p>wingman/param/a-t-min-mps2</p>
          <product>
            <p>wingman/param/speed-protection-per-s</p>
            <difference><p>wingman/param/speed-min-mps</p><p>wingman/cas-mps</p></difference>
          </product>
        </max>
      </function>
    </fcs_function>
    <fcs_function name="wingman/a-t-hi-mps2">
      <function>
        <max>
          <p>wingman/a-t-lo-mps2</p>
          <min>
            <p>wingman/param/a-t-max-mps2</p>
            <product>
              <p>wingman/param/speed-protection-per-s</p>
              <difference><p>wingman/param/speed-max-mps</p><p>wingman/cas-mps</p></difference>
            </product>
          </min>
        </max>
      </function>
    </fcs_function>
    <fcs_function name="wingman/a-t-c-mps2">
      <function>
        <ifthen>
          <lt><p>wingman/a-t-mps2</p><p>wingman/a-t-lo-mps2</p></lt>
          <p>wingman/a-t-lo-mps2</p>
          <ifthen>
            <gt><p>wingman/a-t-mps2</p><p>wingman/a-t-hi-mps2</p></gt>
            <p>wingman/a-t-hi-mps2</p>
            <p>wingman/a-t-mps2</p>
          </ifthen>
        </ifthen>
      </function>
    </fcs_function>
    <fcs_function name="wingman/phi-c-rad">
      <function>
        <ifthen>
          <lt>
            <p>wingman/phi-rad</p>
            <product><v>-1</v><p>wingman/param/bank-max-rad</p></product>
          </lt>
          <product><v>-1</v><p>wingman/param/bank-max-rad</p></product>
          <ifthen>
            <gt><p>wingman/phi-rad</p><p>wingman/param/bank-max-rad</p></gt>
            <p>wingman/param/bank-max-rad</p>
            <p>wingman/phi-rad</p>
          </ifthen>
        </ifthen>
      </function>
    </fcs_function>

    <!-- Load band by priority (InnerLoops._load_band): alpha and structure > speed > path angle,
         each band kept inside the one above it (nested_band: floor clipped into the outer band,
         then the ceiling between that floor and the outer ceiling). g is g-vert-mps2. -->
    <fcs_function name="wingman/v-dot-wanted-mps2">
      <function>
        <difference>
          <p>wingman/a-t-mps2</p>
          <product><p>wingman/g-vert-mps2</p><p>wingman/sg</p></product>
        </difference>
      </function>
    </fcs_function>
    <fcs_function name="wingman/gamma-hi-rad">
      <function>
        <min>
          <p>wingman/param/climb-max-rad</p>
          <asin>
            <max>
              <v>-1</v>
              <min>
                <v>1</v>
                <quotient>
                  <difference>
                    <p>wingman/param/a-t-max-mps2</p>
                    <p>wingman/v-dot-wanted-mps2</p>
                  </difference>
                  <p>wingman/g-vert-mps2</p>
                </quotient>
              </min>
            </max>
          </asin>
        </min>
      </function>
    </fcs_function>
    <fcs_function name="wingman/gamma-lo-rad">
      <function>
        <max>
          <product><v>-1</v><p>wingman/param/dive-max-rad</p></product>
          <min>
            <v>0</v>
            <asin>
              <max>
                <v>-1</v>
                <min>
                  <v>1</v>
                  <quotient>
                    <difference>
                      <p>wingman/param/a-t-min-mps2</p>
                      <p>wingman/v-dot-wanted-mps2</p>
                    </difference>
                    <p>wingman/g-vert-mps2</p>
                  </quotient>
                </min>
              </max>
            </asin>
          </min>
        </max>
      </function>
    </fcs_function>
    <fcs_function name="wingman/n-level">
      <function>
        <quotient>
          <product><p>wingman/g-vert-mps2</p><p>wingman/cg</p></product>
          <product>
            <v>9.80665</v>
            <max><v>0.2</v><cos><p>wingman/phi-c-rad</p></cos></max>
          </product>
        </quotient>
      </function>
    </fcs_function>
    <!-- 1. alpha and structure -->
    <fcs_function name="wingman/n-hi-alpha">
      <function>
        <min>
          <p>wingman/param/n-max</p>
          <sum>
            <p>accelerations/Nz</p>
            <product>
              <p>wingman/param/alpha-lift-gain-per-pa</p>
              <p>aero/qbar-psf</p>
              <v>47.8802589804</v>
              <difference><p>wingman/param/alpha-max-rad</p><p>aero/alpha-rad</p></difference>
            </product>
          </sum>
        </min>
      </function>
    </fcs_function>
    <fcs_function name="wingman/n-lo-alpha">
      <function><min><p>wingman/param/n-min</p><p>wingman/n-hi-alpha</p></min></function>
    </fcs_function>
    <!-- 2. speed (calibrated airspeed) -->
    <fcs_function name="wingman/n-lo-speed">
      <function>
        <max>
          <p>wingman/n-lo-alpha</p>
          <min>
            <p>wingman/n-hi-alpha</p>
            <sum>
              <p>wingman/n-level</p>
              <product>
                <p>wingman/param/speed-pitch-protection-per-mps</p>
                <difference><p>wingman/cas-mps</p><p>wingman/param/speed-max-mps</p></difference>
              </product>
            </sum>
          </min>
        </max>
      </function>
    </fcs_function>
    <fcs_function name="wingman/n-hi-speed">
      <function>
        <max>
          <p>wingman/n-lo-speed</p>
          <min>
            <p>wingman/n-hi-alpha</p>
            <difference>
              <p>wingman/n-level</p>
              <product>
                <p>wingman/param/speed-pitch-protection-per-mps</p>
                <difference><p>wingman/param/speed-min-mps</p><p>wingman/cas-mps</p></difference>
              </product>
            </difference>
          </min>
        </max>
      </function>
    </fcs_function>
    <!-- 3. air-path angle -->
    <fcs_function name="wingman/n-lo">
      <function>
        <max>
          <p>wingman/n-lo-speed</p>
          <min>
            <p>wingman/n-hi-speed</p>
            <difference>
              <p>wingman/n-level</p>
              <product>
                <p>wingman/param/path-protection-per-rad</p>
                <difference><p>wingman/gamma-air-rad</p><p>wingman/gamma-lo-rad</p></difference>
              </product>
            </difference>
          </min>
        </max>
      </function>
    </fcs_function>
    <fcs_function name="wingman/n-hi">
      <function>
        <max>
          <p>wingman/n-lo</p>
          <min>
            <p>wingman/n-hi-speed</p>
            <sum>
              <p>wingman/n-level</p>
              <product>
                <p>wingman/param/path-protection-per-rad</p>
                <difference><p>wingman/gamma-hi-rad</p><p>wingman/gamma-air-rad</p></difference>
              </product>
            </sum>
          </min>
        </max>
      </function>
    </fcs_function>
    <fcs_function name="wingman/n-c">
      <function>
        <ifthen>
          <lt><p>wingman/n</p><p>wingman/n-lo</p></lt>
          <p>wingman/n-lo</p>
          <ifthen>
            <gt><p>wingman/n</p><p>wingman/n-hi</p></gt>
            <p>wingman/n-hi</p>
            <p>wingman/n</p>
          </ifthen>
        </ifthen>
      </function>
    </fcs_function>
    <fcs_function name="wingman/clipped">
      <function>
        <or>
          <nq><p>wingman/a-t-c-mps2</p><p>wingman/a-t-mps2</p></nq>
          <nq><p>wingman/n-c</p><p>wingman/n</p></nq>
          <nq><p>wingman/phi-c-rad</p><p>wingman/phi-rad</p></nq>
        </or>
      </function>
    </fcs_function>

    <!-- |forward(clipped) - forward(command)| (0 when nothing was clipped): Xi is a rotation,
         so the norm in the path frame -->
    <fcs_function name="wingman/clip-mps2">
      <function>
        <ifthen>
          <p>wingman/clipped</p>
          <sqrt>
            <sum>
              <pow>
                <difference><p>wingman/a-t-c-mps2</p><p>wingman/a-t-mps2</p></difference>
                <v>2</v>
              </pow>
              <pow>
                <product>
                  <v>9.80665</v>
                  <difference>
                    <product><p>wingman/n-c</p><sin><p>wingman/phi-c-rad</p></sin></product>
                    <product><p>wingman/n</p><sin><p>wingman/phi-rad</p></sin></product>
                  </difference>
                </product>
                <v>2</v>
              </pow>
              <pow>
                <product>
                  <v>9.80665</v>
                  <difference>
                    <product><p>wingman/n-c</p><cos><p>wingman/phi-c-rad</p></cos></product>
                    <product><p>wingman/n</p><cos><p>wingman/phi-rad</p></cos></product>
                  </difference>
                </product>
                <v>2</v>
              </pow>
            </sum>
          </sqrt>
          <v>0</v>
        </ifthen>
      </function>
    </fcs_function>

    <!-- Measured specific force: body FRD = g0 (Nx, Ny, -Nz), rotated to NED by the Euler angles, then ENU -->
    <fcs_function name="wingman/sin-phi">
      <function><sin><p>attitude/phi-rad</p></sin></function>
    </fcs_function>
    <fcs_function name="wingman/cos-phi">
      <function><cos><p>attitude/phi-rad</p></cos></function>
    </fcs_function>
    <fcs_function name="wingman/sin-theta">
      <function><sin><p>attitude/theta-rad</p></sin></function>
    </fcs_function>
    <fcs_function name="wingman/cos-theta">
      <function><cos><p>attitude/theta-rad</p></cos></function>
    </fcs_function>
    <fcs_function name="wingman/sin-psi">
      <function><sin><p>attitude/psi-rad</p></sin></function>
    </fcs_function>
    <fcs_function name="wingman/cos-psi">
      <function><cos><p>attitude/psi-rad</p></cos></function>
    </fcs_function>
    <fcs_function name="wingman/f-north-mps2">
      <function>
        <product>
          <v>9.80665</v>
          <sum>
            <product><p>wingman/cos-theta</p><p>wingman/cos-psi</p><p>accelerations/Nx</p></product>
            <product>
              <difference>
                <product>
                  <p>wingman/sin-phi</p>
                  <p>wingman/sin-theta</p>
                  <p>wingman/cos-psi</p>
                </product>
                <product><p>wingman/cos-phi</p><p>wingman/sin-psi</p></product>
              </difference>
              <p>accelerations/Ny</p>
            </product>
            <product>
              <v>-1</v>
              <sum>
                <product>
                  <p>wingman/cos-phi</p>
                  <p>wingman/sin-theta</p>
                  <p>wingman/cos-psi</p>
                </product>
                <product><p>wingman/sin-phi</p><p>wingman/sin-psi</p></product>
              </sum>
              <p>accelerations/Nz</p>
            </product>
          </sum>
        </product>
      </function>
    </fcs_function>
    <fcs_function name="wingman/f-east-mps2">
      <function>
        <product>
          <v>9.80665</v>
          <sum>
            <product><p>wingman/cos-theta</p><p>wingman/sin-psi</p><p>accelerations/Nx</p></product>
            <product>
              <sum>
                <product>
                  <p>wingman/sin-phi</p>
                  <p>wingman/sin-theta</p>
                  <p>wingman/sin-psi</p>
                </product>
                <product><p>wingman/cos-phi</p><p>wingman/cos-psi</p></product>
              </sum>
              <p>accelerations/Ny</p>
            </product>
            <product>
              <v>-1</v>
              <difference>
                <product>
                  <p>wingman/cos-phi</p>
                  <p>wingman/sin-theta</p>
                  <p>wingman/sin-psi</p>
                </product>
                <product><p>wingman/sin-phi</p><p>wingman/cos-psi</p></product>
              </difference>
              <p>accelerations/Nz</p>
            </product>
          </sum>
        </product>
      </function>
    </fcs_function>
    <fcs_function name="wingman/f-up-mps2">
      <function>
        <product>
          <v>9.80665</v>
          <sum>
            <product><p>wingman/sin-theta</p><p>accelerations/Nx</p></product>
            <product>
              <v>-1</v>
              <p>wingman/sin-phi</p>
              <p>wingman/cos-theta</p>
              <p>accelerations/Ny</p>
            </product>
            <product><p>wingman/cos-phi</p><p>wingman/cos-theta</p><p>accelerations/Nz</p></product>
          </sum>
        </product>
      </function>
    </fcs_function>

    <!-- ... and its path-frame components Xi^T f -->
    <fcs_function name="wingman/a-t-meas-mps2">
      <function>
        <sum>
          <product>
            <p>wingman/cg</p>
            <sum>
              <product><p>wingman/cc</p><p>wingman/f-east-mps2</p></product>
              <product><p>wingman/sc</p><p>wingman/f-north-mps2</p></product>
            </sum>
          </product>
          <product><p>wingman/sg</p><p>wingman/f-up-mps2</p></product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="wingman/a-l-meas-mps2">
      <function>
        <difference>
          <product><p>wingman/cc</p><p>wingman/f-north-mps2</p></product>
          <product><p>wingman/sc</p><p>wingman/f-east-mps2</p></product>
        </difference>
      </function>
    </fcs_function>
    <fcs_function name="wingman/a-n-meas-mps2">
      <function>
        <difference>
          <product><p>wingman/cg</p><p>wingman/f-up-mps2</p></product>
          <product>
            <p>wingman/sg</p>
            <sum>
              <product><p>wingman/cc</p><p>wingman/f-east-mps2</p></product>
              <product><p>wingman/sc</p><p>wingman/f-north-mps2</p></product>
            </sum>
          </product>
        </difference>
      </function>
    </fcs_function>

    <!-- 3. Lift vector (left, up) with integral action on its measured error, held while clipped -->
    <fcs_function name="wingman/a-l-c-mps2">
      <function>
        <product>
          <v>-1</v>
          <p>wingman/n-c</p>
          <v>9.80665</v>
          <sin><p>wingman/phi-c-rad</p></sin>
        </product>
      </function>
    </fcs_function>
    <fcs_function name="wingman/a-n-c-mps2">
      <function>
        <product>
          <p>wingman/n-c</p>
          <v>9.80665</v>
          <cos><p>wingman/phi-c-rad</p></cos>
        </product>
      </function>
    </fcs_function>
    <fcs_function name="wingman/i-lat">
      <function>
        <ifthen>
          <p>wingman/clipped</p>
          <p>wingman/i-lat</p>
          <sum>
            <p>wingman/i-lat</p>
            <product>
              <difference><p>wingman/a-l-c-mps2</p><p>wingman/a-l-meas-mps2</p></difference>
              <p>wingman/param/dt-s</p>
            </product>
          </sum>
        </ifthen>
      </function>
    </fcs_function>
    <fcs_function name="wingman/i-up">
      <function>
        <ifthen>
          <p>wingman/clipped</p>
          <p>wingman/i-up</p>
          <sum>
            <p>wingman/i-up</p>
            <product>
              <difference><p>wingman/a-n-c-mps2</p><p>wingman/a-n-meas-mps2</p></difference>
              <p>wingman/param/dt-s</p>
            </product>
          </sum>
        </ifthen>
      </function>
    </fcs_function>
    <fcs_function name="wingman/a-l-cmd-mps2">
      <function>
        <sum>
          <p>wingman/a-l-c-mps2</p>
          <product><p>wingman/param/lift-i</p><p>wingman/i-lat</p></product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="wingman/a-n-cmd-mps2">
      <function>
        <sum>
          <p>wingman/a-n-c-mps2</p>
          <product><p>wingman/param/lift-i</p><p>wingman/i-up</p></product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="wingman/phi-raw-rad">
      <function>
        <atan2>
          <product><v>-1</v><p>wingman/a-l-cmd-mps2</p></product>
          <p>wingman/a-n-cmd-mps2</p>
        </atan2>
      </function>
    </fcs_function>
    <fcs_function name="wingman/phi-cmd-rad">
      <function>
        <ifthen>
          <lt>
            <p>wingman/phi-raw-rad</p>
            <product><v>-1</v><p>wingman/param/bank-max-rad</p></product>
          </lt>
          <product><v>-1</v><p>wingman/param/bank-max-rad</p></product>
          <ifthen>
            <gt><p>wingman/phi-raw-rad</p><p>wingman/param/bank-max-rad</p></gt>
            <p>wingman/param/bank-max-rad</p>
            <p>wingman/phi-raw-rad</p>
          </ifthen>
        </ifthen>
      </function>
    </fcs_function>
    <fcs_function name="wingman/n-raw">
      <function>
        <quotient>
          <sqrt>
            <sum>
              <product><p>wingman/a-l-cmd-mps2</p><p>wingman/a-l-cmd-mps2</p></product>
              <product><p>wingman/a-n-cmd-mps2</p><p>wingman/a-n-cmd-mps2</p></product>
            </sum>
          </sqrt>
          <v>9.80665</v>
        </quotient>
      </function>
    </fcs_function>
    <fcs_function name="wingman/n-cmd">
      <function>
        <ifthen>
          <lt><p>wingman/n-raw</p><p>wingman/n-lo</p></lt>
          <p>wingman/n-lo</p>
          <ifthen>
            <gt><p>wingman/n-raw</p><p>wingman/n-hi</p></gt>
            <p>wingman/n-hi</p>
            <p>wingman/n-raw</p>
          </ifthen>
        </ifthen>
      </function>
    </fcs_function>

    <!-- Bank -> aileron: PD on phi and roll rate -->
    <fcs_function name="wingman/aileron">
      <function>
        <sum>
          <p>wingman/param/trim-aileron</p>
          <product>
            <p>wingman/param/bank-p</p>
            <difference><p>wingman/phi-cmd-rad</p><p>attitude/phi-rad</p></difference>
          </product>
          <product><v>-1</v><p>wingman/param/roll-rate-d</p><p>velocities/p-rad_sec</p></product>
        </sum>
      </function>
      <clipto><min>-1</min><max>1</max></clipto>
      <output>fcs/aileron-cmd-norm</output>
    </fcs_function>

    <!-- Load factor -> elevator: PI on measured Nz with pitch damping; integral held while saturated -->
    <fcs_function name="wingman/e-n">
      <function><difference><p>wingman/n-cmd</p><p>accelerations/Nz</p></difference></function>
    </fcs_function>
    <!-- The alpha limiter: nose down in proportion to the alpha beyond the protection, led by
         its rate over the last period (wingman/alpha-prev-rad, stored at the end of the
         channel; 0 on the first period) -->
    <fcs_function name="wingman/alpha-rate-rad_s">
      <function>
        <ifthen>
          <p>wingman/primed</p>
          <quotient>
            <difference><p>aero/alpha-rad</p><p>wingman/alpha-prev-rad</p></difference>
            <p>wingman/param/dt-s</p>
          </quotient>
          <v>0</v>
        </ifthen>
      </function>
    </fcs_function>
    <fcs_function name="wingman/alpha-excess-rad">
      <function>
        <max>
          <v>0</v>
          <difference>
            <sum>
              <p>aero/alpha-rad</p>
              <product><p>wingman/param/alpha-lead-s</p><p>wingman/alpha-rate-rad_s</p></product>
            </sum>
            <p>wingman/param/alpha-max-rad</p>
          </difference>
        </max>
      </function>
    </fcs_function>
    <fcs_function name="wingman/elevator-raw">
      <function>
        <sum>
          <p>wingman/param/trim-elevator</p>
          <product><v>-1</v><p>wingman/param/load-p</p><p>wingman/e-n</p></product>
          <product><v>-1</v><p>wingman/param/load-i</p><p>wingman/i-load</p></product>
          <product><p>wingman/param/pitch-rate-d</p><p>velocities/q-rad_sec</p></product>
          <product><p>wingman/param/alpha-p</p><p>wingman/alpha-excess-rad</p></product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="wingman/i-load">
      <function>
        <ifthen>
          <and>
            <gt><p>wingman/elevator-raw</p><v>-1</v></gt>
            <lt><p>wingman/elevator-raw</p><v>1</v></lt>
            <or>
              <eq><p>wingman/alpha-excess-rad</p><v>0</v></eq>
              <lt><p>wingman/e-n</p><v>0</v></lt>
            </or>
          </and>
          <sum>
            <p>wingman/i-load</p>
            <product><p>wingman/e-n</p><p>wingman/param/dt-s</p></product>
          </sum>
          <p>wingman/i-load</p>
        </ifthen>
      </function>
    </fcs_function>
    <fcs_function name="wingman/elevator">
      <function><p>wingman/elevator-raw</p></function>
      <clipto><min>-1</min><max>1</max></clipto>
      <output>fcs/elevator-cmd-norm</output>
    </fcs_function>

    <!-- Along-track specific force -> throttle: feed-forward + PI; integral held while saturated -->
    <fcs_function name="wingman/e-t-mps2">
      <function>
        <difference><p>wingman/a-t-c-mps2</p><p>wingman/a-t-meas-mps2</p></difference>
      </function>
    </fcs_function>
    <fcs_function name="wingman/throttle-raw">
      <function>
        <sum>
          <p>wingman/param/trim-throttle</p>
          <product><p>wingman/param/thrust-ff</p><p>wingman/a-t-c-mps2</p></product>
          <product><p>wingman/param/thrust-p</p><p>wingman/e-t-mps2</p></product>
          <product><p>wingman/param/thrust-i</p><p>wingman/i-thrust</p></product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="wingman/i-thrust">
      <function>
        <ifthen>
          <and>
            <gt><p>wingman/throttle-raw</p><v>0</v></gt>
            <lt><p>wingman/throttle-raw</p><v>1</v></lt>
          </and>
          <sum>
            <p>wingman/i-thrust</p>
            <product><p>wingman/e-t-mps2</p><p>wingman/param/dt-s</p></product>
          </sum>
          <p>wingman/i-thrust</p>
        </ifthen>
      </function>
    </fcs_function>
    <fcs_function name="wingman/throttle">
      <function><p>wingman/throttle-raw</p></function>
      <clipto><min>0</min><max>1</max></clipto>
      <output>fcs/throttle-cmd-norm</output>
    </fcs_function>

    <!-- Sideslip -> rudder -->
    <fcs_function name="wingman/rudder">
      <function>
        <difference>
          <p>wingman/param/trim-rudder</p>
          <product><p>wingman/param/sideslip-p</p><p>aero/beta-rad</p></product>
        </difference>
      </function>
      <clipto><min>-1</min><max>1</max></clipto>
      <output>fcs/rudder-cmd-norm</output>
    </fcs_function>

    <!-- Once per control period: store alpha for the next period's rate, clear the go flag -->
    <fcs_function name="wingman/store-alpha">
      <function><p>aero/alpha-rad</p></function>
      <output>wingman/alpha-prev-rad</output>
    </fcs_function>
    <fcs_function name="wingman/set-primed">
      <function><v>1</v></function>
      <output>wingman/primed</output>
    </fcs_function>
    <fcs_function name="wingman/done">
      <function><v>0</v></function>
      <output>wingman/go</output>
    </fcs_function>
  </channel>

  <!-- Air data, every frame, after the inner loops: the total wind of this frame (FGWinds runs
       before the systems), stored for the next frame's inner loops, which so see the wind of
       the frame Python read (in a gust or turbulence the wind changes every frame, even in a
       frame run with integration suspended). -->
  <channel name="wingman air data">
    <fcs_function name="wingman/store-wind-east">
      <function><p>atmosphere/total-wind-east-fps</p></function>
      <output>wingman/wind-east-fps</output>
    </fcs_function>
    <fcs_function name="wingman/store-wind-north">
      <function><p>atmosphere/total-wind-north-fps</p></function>
      <output>wingman/wind-north-fps</output>
    </fcs_function>
    <fcs_function name="wingman/store-wind-down">
      <function><p>atmosphere/total-wind-down-fps</p></function>
      <output>wingman/wind-down-fps</output>
    </fcs_function>
  </channel>
</system>
