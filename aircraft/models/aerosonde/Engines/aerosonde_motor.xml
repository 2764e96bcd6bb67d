<?xml version="1.0"?>
<!--
  The electric motor of Wingman's Aerosonde model (aircraft/models/aerosonde): JSBSim's
  brushless DC motor, which is the source's motor model.

  Source: R. W. Beard and T. W. McLain, "Small Unmanned Aircraft: Theory and Practice",
  Princeton University Press, 2012, Chapter 4, updated propulsion model of the book's
  supplementary material (uavbook.byu.edu, "mavsim" parameters of the Aerosonde):
      V_in = delta_t V_max,  Q_motor = K_Q ((V_in - K_V Omega) / R - i0)
  with K_V = 145 rpm/V (K_V = K_Q = 60 / (2 pi 145) = 0.0659 V s/rad), R = 0.042 Ohm,
  i0 = 1.5 A and V_max = 12 cells x 3.7 V = 44.4 V; the propeller turns where Q_motor equals its
  torque (Engines/aerosonde_prop.xml).

  JSBSim's FGBrushLessDCMotor computes the same: current (V - rpm / K_V) / R, torque
  (current - i0) / K_V, V = maxvolts times the throttle position. So fcs/throttle-cmd-norm is the
  source's delta_t, the fraction of the battery voltage. As in the source, the current is not
  limited (no speed-controller limit; about 21 A at full throttle and 25 m/s, 12 A at the trim)
  and it reverses (the motor brakes) when the propeller turns faster than K_V V.
-->
<brushless_dc_motor name="Aerosonde brushless DC motor (Beard and McLain, updated propulsion model)">
  <velocityconstant> 145.0 </velocityconstant>
  <coilresistance unit="OHMS"> 0.042 </coilresistance>
  <noloadcurrent unit="AMPERES"> 1.5 </noloadcurrent>
  <maxvolts unit="VOLTS"> 44.4 </maxvolts>
</brushless_dc_motor>
