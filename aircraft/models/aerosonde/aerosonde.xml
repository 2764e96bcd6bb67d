<?xml version="1.0"?>
<!--
  Wingman's Aerosonde: a small electric fixed-wing UAV written for this project as a JSBSim model
  from the published coefficients of

    [BM] R. W. Beard and T. W. McLain, "Small Unmanned Aircraft: Theory and Practice",
         Princeton University Press, 2012: Chapter 4 (forces and moments, Sec. 4.2-4.3), Appendix E
         (the Aerosonde UAV's mass, inertia, geometry and aerodynamic coefficients, Table E.2).
    [BMp] the same book's updated propulsion model, published by the authors with its
         supplementary material (uavbook.byu.edu, the "mavsim" parameters of the Aerosonde): a
         20-inch propeller with thrust and torque coefficients fitted against the advance ratio
         and a brushless DC motor (Engines/aerosonde_prop.xml, Engines/aerosonde_motor.xml).

  The airframe is [BM]'s as published (Appendix E, mass 13.5 kg); the propulsion is [BMp]'s
  because [BM]'s own thrust law, T = 1/2 rho S_prop C_prop ((k_motor delta_t)^2 - Va^2) with
  k_motor = 80 m/s, is an ideal actuator disc with no power (742 N, 5.6 times the weight, at full
  throttle and 25 m/s) and has no advance-ratio tables.

  Conventions. Body axes as JSBSim's (x forward, y right, z down); the structural frame of the
  locations below is JSBSim's (x aft, y right, z up), origin at the centre of gravity. Surface
  deflections in rad, positive as in [BM] Sec. 4.2: elevator trailing edge down (nose down),
  aileron positive for a right-wing-down roll moment, rudder positive for a nose-left yaw moment;
  they are JSBSim's c172p conventions too (fcs/elevator-pos-rad with a negative Cm, ...), so
  Wingman's inner loops (aircraft/inner_loops.xml, inserted by the adapter before the
  flight-control element) fly it as the other airframes. Coefficients are [BM]'s: lift and drag
  in the stability frame, side force in the body frame. JSBSim's LIFT, DRAG and SIDE axes are
  the wind axes, the stability axes rotated by beta: the drag then adds C_D beta to the side
  force's beta derivative (5 % of C_Y,beta; 0.13 % on the dutch roll, tests/test_aerosonde.py).

  Stated assumptions (not in the sources), each repeated where it is used:
  * Stall: [BM]'s own, the blending of the linear lift into a flat plate (Sec. 4.2) with
    M = 50 and alpha0 = 0.4712 rad (27 deg), as published. It puts C_L,max at about 1.6 near
    24 deg, beyond what a 0.19 m chord wing at a Reynolds number of 3e5 reaches (C_L,max 1.0-1.3
    at 13-16 deg); kept because it is the source's. With a break at 16 deg (alpha0 = 0.2793 rad)
    the model's C_L,max is 1.0 at 13.1 deg and its 1-g stall speed 19.9 m/s (measured), the
    trim at 25 m/s and 300 m 1.24 times that: flyable, but not what the source publishes.
  * Drag: [BM] Sec. 4.2, C_D = C_D,p + (C_L0 + C_L,alpha alpha)^2 / (pi e AR) with C_D,p = 0.0437
    (Table E.2); past the stall it is blended (the same sigma) into the flat plate's
    C_D,p + 2 |sin^3 alpha| (the normal force of [BM]'s flat plate, 2 sin^2 alpha, resolved
    along the air path).
  * Coefficients [BM] gives as zero are left out (C_L,q, C_D,q, C_D,delta_e, C_Y,p, C_Y,r,
    C_Y,delta_a, C_ell0, C_n0); pitching moment linear at every alpha.
  * Actuators: hobby servos, 60 deg in 0.15 s (400 deg/s, 6.98 rad/s), throws +-25 deg on every
    surface; no lag beyond the rate limit.
  * Propeller: turning clockwise seen from behind (JSBSim's sense 1), its torque rolling the
    airframe left ([BMp] gives no direction).
  * Ground reactions: three stiff skids, only so that JSBSim has contacts; the model starts in
    the air and Wingman ends a run long before the ground.
-->
<fdm_config name="aerosonde" version="2.0" release="ALPHA">

  <fileheader>
    <author> The Wingman developers </author>
    <filecreationdate> 2026-12-17 </filecreationdate>
    <version> 1.0 </version>
    <description> Aerosonde small UAV from Beard and McLain (2012), Appendix E, electric propulsion
      of the book's updated propulsion model </description>
    <reference refID="BM" author="R. W. Beard, T. W. McLain"
               title="Small Unmanned Aircraft: Theory and Practice" date="2012"/>
  </fileheader>

  <!-- [BM] Table E.2: S = 0.55 m^2, b = 2.8956 m, c = 0.18994 m (AR = b^2 / S = 15.24) -->
  <metrics>
    <wingarea unit="M2"> 0.55 </wingarea>
    <wingspan unit="M"> 2.8956 </wingspan>
    <chord unit="M"> 0.18994 </chord>
    <location name="AERORP" unit="M">
      <!-- the moments of [BM] are about the centre of gravity -->
      <x> 0.0 </x>
      <y> 0.0 </y>
      <z> 0.0 </z>
    </location>
    <location name="EYEPOINT" unit="M">
      <x> -0.3 </x>
      <y> 0.0 </y>
      <z> 0.05 </z>
    </location>
    <location name="VRP" unit="M">
      <x> 0.0 </x>
      <y> 0.0 </y>
      <z> 0.0 </z>
    </location>
  </metrics>

  <!-- [BM] Table E.2: m = 13.5 kg, Jx = 0.8244, Jy = 1.135, Jz = 1.759, Jxz = 0.1204 kg m^2.
       [BM]'s Jxz is the integral of x z dm (Chapter 3: the inertia matrix carries -Jxz off the
       diagonal). JSBSim's ixz is the entry of the inertia tensor itself, minus that integral
       (JSBSim issues #125 and #440, FGMassBalance.h), so it is entered as -0.1204: with +0.1204
       the roll mode and the dutch roll come out as the source's with the sign of Jxz reversed
       (tests/test_aerosonde.py). No point masses, no tanks: [loading] keeps the published
       mass. -->
  <mass_balance>
    <ixx unit="KG*M2"> 0.8244 </ixx>
    <iyy unit="KG*M2"> 1.135 </iyy>
    <izz unit="KG*M2"> 1.759 </izz>
    <ixz unit="KG*M2"> -0.1204 </ixz>
    <emptywt unit="KG"> 13.5 </emptywt>
    <location name="CG" unit="M">
      <x> 0.0 </x>
      <y> 0.0 </y>
      <z> 0.0 </z>
    </location>
  </mass_balance>

  <!-- Assumption: three skids 0.2 m below the centre of gravity, 20 kN/m together (a static
       deflection of 7 mm under the 132 N weight), damped near critically. Only so that JSBSim
       has contacts. -->
  <ground_reactions>
    <contact type="BOGEY" name="NOSE_SKID">
      <location unit="M">
        <x> -0.5 </x>
        <y> 0.0 </y>
        <z> -0.2 </z>
      </location>
      <static_friction> 0.5 </static_friction>
      <dynamic_friction> 0.4 </dynamic_friction>
      <rolling_friction> 0.1 </rolling_friction>
      <spring_coeff unit="N/M"> 4000.0 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 300.0 </damping_coeff>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable> 0 </retractable>
    </contact>
    <contact type="BOGEY" name="LEFT_SKID">
      <location unit="M">
        <x> 0.1 </x>
        <y> -0.4 </y>
        <z> -0.2 </z>
      </location>
      <static_friction> 0.5 </static_friction>
      <dynamic_friction> 0.4 </dynamic_friction>
      <rolling_friction> 0.1 </rolling_friction>
      <spring_coeff unit="N/M"> 8000.0 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 500.0 </damping_coeff>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable> 0 </retractable>
    </contact>
    <contact type="BOGEY" name="RIGHT_SKID">
      <location unit="M">
        <x> 0.1 </x>
        <y> 0.4 </y>
        <z> -0.2 </z>
      </location>
      <static_friction> 0.5 </static_friction>
      <dynamic_friction> 0.4 </dynamic_friction>
      <rolling_friction> 0.1 </rolling_friction>
      <spring_coeff unit="N/M"> 8000.0 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 500.0 </damping_coeff>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable> 0 </retractable>
    </contact>
  </ground_reactions>

  <!-- [BMp]: one 20 in propeller on the body x axis, its thrust through the centre of gravity as
       in [BM] Sec. 4.3 (no thrust moment), driven by the brushless DC motor of
       Engines/aerosonde_motor.xml (fcs/throttle-cmd-norm is the fraction of the battery
       voltage, [BMp]'s delta_t). -->
  <propulsion>
    <engine file="aerosonde_motor">
      <location unit="M">
        <x> -0.6 </x>
        <y> 0.0 </y>
        <z> 0.0 </z>
      </location>
      <orient unit="DEG">
        <roll> 0.0 </roll>
        <pitch> 0.0 </pitch>
        <yaw> 0.0 </yaw>
      </orient>
      <thruster file="aerosonde_prop">
        <location unit="M">
          <x> -0.65 </x>
          <y> 0.0 </y>
          <z> 0.0 </z>
        </location>
        <orient unit="DEG">
          <roll> 0.0 </roll>
          <pitch> 0.0 </pitch>
          <yaw> 0.0 </yaw>
        </orient>
        <sense> 1 </sense>
      </thruster>
    </engine>
  </propulsion>

  <flight_control name="Aerosonde FCS">

    <!-- Surfaces: command (normalised, plus JSBSim's trim command on the elevator) to +-25 deg
         and a hobby servo's rate limit, 60 deg in 0.15 s = 6.98 rad/s (assumptions). -->
    <channel name="Pitch">
      <summer name="fcs/pitch-trim-sum">
        <input>fcs/elevator-cmd-norm</input>
        <input>fcs/pitch-trim-cmd-norm</input>
        <clipto>
          <min> -1 </min>
          <max> 1 </max>
        </clipto>
      </summer>
      <aerosurface_scale name="fcs/elevator-cmd-rad">
        <input>fcs/pitch-trim-sum</input>
        <range>
          <min> -0.436332 </min>
          <max> 0.436332 </max>
        </range>
      </aerosurface_scale>
      <actuator name="fcs/elevator-servo">
        <input>fcs/elevator-cmd-rad</input>
        <rate_limit> 6.981317 </rate_limit>
        <clipto>
          <min> -0.436332 </min>
          <max> 0.436332 </max>
        </clipto>
        <output>fcs/elevator-pos-rad</output>
      </actuator>
      <aerosurface_scale name="fcs/elevator-pos-normalizer">
        <input>fcs/elevator-pos-rad</input>
        <domain>
          <min> -0.436332 </min>
          <max> 0.436332 </max>
        </domain>
        <range>
          <min> -1 </min>
          <max> 1 </max>
        </range>
        <output>fcs/elevator-pos-norm</output>
      </aerosurface_scale>
    </channel>

    <channel name="Roll">
      <summer name="fcs/roll-trim-sum">
        <input>fcs/aileron-cmd-norm</input>
        <input>fcs/roll-trim-cmd-norm</input>
        <clipto>
          <min> -1 </min>
          <max> 1 </max>
        </clipto>
      </summer>
      <aerosurface_scale name="fcs/aileron-cmd-rad">
        <input>fcs/roll-trim-sum</input>
        <range>
          <min> -0.436332 </min>
          <max> 0.436332 </max>
        </range>
      </aerosurface_scale>
      <actuator name="fcs/aileron-servo">
        <input>fcs/aileron-cmd-rad</input>
        <rate_limit> 6.981317 </rate_limit>
        <clipto>
          <min> -0.436332 </min>
          <max> 0.436332 </max>
        </clipto>
        <output>fcs/left-aileron-pos-rad</output>
      </actuator>
      <!-- [BM]'s delta_a is one signed deflection; the right aileron mirrors it -->
      <pure_gain name="fcs/right-aileron-mirror">
        <input>fcs/left-aileron-pos-rad</input>
        <gain> -1.0 </gain>
        <output>fcs/right-aileron-pos-rad</output>
      </pure_gain>
      <aerosurface_scale name="fcs/aileron-pos-normalizer">
        <input>fcs/left-aileron-pos-rad</input>
        <domain>
          <min> -0.436332 </min>
          <max> 0.436332 </max>
        </domain>
        <range>
          <min> -1 </min>
          <max> 1 </max>
        </range>
        <output>fcs/left-aileron-pos-norm</output>
      </aerosurface_scale>
    </channel>

    <channel name="Yaw">
      <summer name="fcs/yaw-trim-sum">
        <input>fcs/rudder-cmd-norm</input>
        <input>fcs/yaw-trim-cmd-norm</input>
        <clipto>
          <min> -1 </min>
          <max> 1 </max>
        </clipto>
      </summer>
      <aerosurface_scale name="fcs/rudder-cmd-rad">
        <input>fcs/yaw-trim-sum</input>
        <range>
          <min> -0.436332 </min>
          <max> 0.436332 </max>
        </range>
      </aerosurface_scale>
      <actuator name="fcs/rudder-servo">
        <input>fcs/rudder-cmd-rad</input>
        <rate_limit> 6.981317 </rate_limit>
        <clipto>
          <min> -0.436332 </min>
          <max> 0.436332 </max>
        </clipto>
        <output>fcs/rudder-pos-rad</output>
      </actuator>
      <aerosurface_scale name="fcs/rudder-pos-normalizer">
        <input>fcs/rudder-pos-rad</input>
        <domain>
          <min> -0.436332 </min>
          <max> 0.436332 </max>
        </domain>
        <range>
          <min> -1 </min>
          <max> 1 </max>
        </range>
        <output>fcs/rudder-pos-norm</output>
      </aerosurface_scale>
    </channel>
  </flight_control>

  <!-- [BM] Chapter 4 with Table E.2. qbar S (and b or c) make the force (lbf) and moment
       (lbf ft) of each coefficient; aero/bi2vel = b / (2 V) and aero/ci2vel = c / (2 V) are the
       non-dimensional rate factors of [BM] Sec. 4.2. -->
  <aerodynamics>

    <!-- The range of alpha a trim searches (JSBSim reads no other limit from the model): from
         -0.1 rad to 0.42 rad (24 deg), about the lift maximum of [BM]'s stall -->
    <alphalimits unit="RAD">
      <min> -0.1 </min>
      <max> 0.42 </max>
    </alphalimits>

    <!-- sigma(alpha) of [BM] Sec. 4.2, M = 50, alpha0 = 0.4712 rad (Table E.2):
         sigma = (1 + e^(-M (alpha - alpha0)) + e^(M (alpha + alpha0)))
                 / ((1 + e^(-M (alpha - alpha0))) (1 + e^(M (alpha + alpha0)))) -->
    <function name="aero/function/stall-sigma">
      <quotient>
        <sum>
          <value>1.0</value>
          <exp><product><value>-50.0</value><difference><property>aero/alpha-rad</property><value>0.4712</value></difference></product></exp>
          <exp><product><value>50.0</value><sum><property>aero/alpha-rad</property><value>0.4712</value></sum></product></exp>
        </sum>
        <product>
          <sum>
            <value>1.0</value>
            <exp><product><value>-50.0</value><difference><property>aero/alpha-rad</property><value>0.4712</value></difference></product></exp>
          </sum>
          <sum>
            <value>1.0</value>
            <exp><product><value>50.0</value><sum><property>aero/alpha-rad</property><value>0.4712</value></sum></product></exp>
          </sum>
        </product>
      </quotient>
    </function>

    <!-- [BM] Sec. 4.2, the linear lift: C_L0 + C_L,alpha alpha with C_L0 = 0.28, C_L,alpha = 3.45 /rad -->
    <function name="aero/function/CL-linear">
      <sum>
        <value>0.28</value>
        <product><value>3.45</value><property>aero/alpha-rad</property></product>
      </sum>
    </function>

    <axis name="LIFT">
      <!-- [BM] Sec. 4.2: C_L(alpha) = (1 - sigma) (C_L0 + C_L,alpha alpha)
                                     + sigma 2 sign(alpha) sin^2(alpha) cos(alpha) -->
      <function name="aero/force/Lift_alpha">
        <description>Lift due to alpha, linear then flat plate past the stall</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <sum>
            <product>
              <difference><value>1.0</value><property>aero/function/stall-sigma</property></difference>
              <property>aero/function/CL-linear</property>
            </product>
            <product>
              <property>aero/function/stall-sigma</property>
              <value>2.0</value>
              <sign><property>aero/alpha-rad</property></sign>
              <sin><property>aero/alpha-rad</property></sin>
              <sin><property>aero/alpha-rad</property></sin>
              <cos><property>aero/alpha-rad</property></cos>
            </product>
          </sum>
        </product>
      </function>
      <!-- [BM] Table E.2: C_L,delta_e = -0.36 /rad (as published; C_L,q = 0) -->
      <function name="aero/force/Lift_elevator">
        <description>Lift due to elevator</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-pos-rad</property>
          <value>-0.36</value>
        </product>
      </function>
    </axis>

    <axis name="DRAG">
      <!-- [BM] Sec. 4.2: C_D = C_D,p + (C_L0 + C_L,alpha alpha)^2 / (pi e AR), C_D,p = 0.0437,
           e = 0.9, AR = 2.8956^2 / 0.55 = 15.2445, pi e AR = 43.103; past the stall blended by
           sigma into C_D,p + 2 |sin^3 alpha| (assumption, see the header). C_D,delta_e = 0,
           C_D,q = 0 in [BM]. -->
      <function name="aero/force/Drag_alpha">
        <description>Drag due to alpha: parabolic polar, flat plate past the stall</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <sum>
            <value>0.0437</value>
            <product>
              <difference><value>1.0</value><property>aero/function/stall-sigma</property></difference>
              <quotient>
                <product>
                  <property>aero/function/CL-linear</property>
                  <property>aero/function/CL-linear</property>
                </product>
                <value>43.103</value>
              </quotient>
            </product>
            <product>
              <property>aero/function/stall-sigma</property>
              <value>2.0</value>
              <abs>
                <product>
                  <sin><property>aero/alpha-rad</property></sin>
                  <sin><property>aero/alpha-rad</property></sin>
                  <sin><property>aero/alpha-rad</property></sin>
                </product>
              </abs>
            </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <!-- [BM] Table E.2: C_Y,beta = -0.98, C_Y,delta_r = -0.17 (C_Y0, C_Y,p, C_Y,r, C_Y,delta_a = 0) -->
      <function name="aero/force/Side_beta">
        <description>Side force due to sideslip</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/beta-rad</property>
          <value>-0.98</value>
        </product>
      </function>
      <function name="aero/force/Side_rudder">
        <description>Side force due to rudder</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/rudder-pos-rad</property>
          <value>-0.17</value>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <!-- [BM] Table E.2: C_ell,beta = -0.12, C_ell,p = -0.26, C_ell,r = 0.14,
           C_ell,delta_a = 0.08, C_ell,delta_r = 0.105 -->
      <function name="aero/moment/Roll_beta">
        <description>Roll moment due to sideslip</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property>
          <value>-0.12</value>
        </product>
      </function>
      <function name="aero/moment/Roll_p">
        <description>Roll moment due to roll rate</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value>-0.26</value>
        </product>
      </function>
      <function name="aero/moment/Roll_r">
        <description>Roll moment due to yaw rate</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value>0.14</value>
        </product>
      </function>
      <function name="aero/moment/Roll_aileron">
        <description>Roll moment due to aileron</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/left-aileron-pos-rad</property>
          <value>0.08</value>
        </product>
      </function>
      <function name="aero/moment/Roll_rudder">
        <description>Roll moment due to rudder</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value>0.105</value>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <!-- [BM] Table E.2: C_m0 = -0.02338, C_m,alpha = -0.38, C_m,q = -3.6, C_m,delta_e = -0.5 -->
      <function name="aero/moment/Pitch_zero_and_alpha">
        <description>Pitch moment at zero alpha and due to alpha</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <sum>
            <value>-0.02338</value>
            <product><value>-0.38</value><property>aero/alpha-rad</property></product>
          </sum>
        </product>
      </function>
      <function name="aero/moment/Pitch_q">
        <description>Pitch moment due to pitch rate</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value>-3.6</value>
        </product>
      </function>
      <function name="aero/moment/Pitch_elevator">
        <description>Pitch moment due to elevator</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>fcs/elevator-pos-rad</property>
          <value>-0.5</value>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <!-- [BM] Table E.2: C_n,beta = 0.25, C_n,p = 0.022, C_n,r = -0.35, C_n,delta_a = 0.06,
           C_n,delta_r = -0.032 -->
      <function name="aero/moment/Yaw_beta">
        <description>Yaw moment due to sideslip</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property>
          <value>0.25</value>
        </product>
      </function>
      <function name="aero/moment/Yaw_p">
        <description>Yaw moment due to roll rate</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value>0.022</value>
        </product>
      </function>
      <function name="aero/moment/Yaw_r">
        <description>Yaw moment due to yaw rate</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value>-0.35</value>
        </product>
      </function>
      <function name="aero/moment/Yaw_aileron">
        <description>Yaw moment due to aileron</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/left-aileron-pos-rad</property>
          <value>0.06</value>
        </product>
      </function>
      <function name="aero/moment/Yaw_rudder">
        <description>Yaw moment due to rudder</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value>-0.032</value>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
