<?xml version="1.0"?>
<!--
  The 20-inch fixed-pitch propeller of Wingman's Aerosonde model (aircraft/models/aerosonde).

  Source: R. W. Beard and T. W. McLain, "Small Unmanned Aircraft: Theory and Practice",
  Princeton University Press, 2012, Chapter 4, in the updated propulsion model the authors
  publish with the book's supplementary material (uavbook.byu.edu, the "mavsim" parameter file
  of the Aerosonde): D_prop = 20 in = 0.508 m and the fits, against the advance ratio
  J = V / (n D) (n in rev/s), of the thrust and torque coefficients
      C_T(J) = C_T0 + C_T1 J + C_T2 J^2,  C_T0 = 0.09357, C_T1 = -0.06044, C_T2 = -0.1079
      C_Q(J) = C_Q0 + C_Q1 J + C_Q2 J^2,  C_Q0 = 0.005230, C_Q1 = 0.004970, C_Q2 = -0.01664
  so that T = rho n^2 D^4 C_T and Q = rho n^2 D^5 C_Q. JSBSim's propeller takes the power
  coefficient C_P = P / (rho n^3 D^5) = 2 pi C_Q, tabulated below (every 0.025 in J: linear
  interpolation is within 1e-5 of the quadratics).

  Assumptions (not in the source):
  * The fits are used up to J = 1.2, beyond the windmilling point (C_T = 0 at J = 0.692,
    C_Q = 0 at J = 0.730); JSBSim holds the end values outside the table.
  * ixx, the spinning inertia of propeller and motor rotor: 0.003 kg m^2 (a 0.12 kg blade
    pair as a uniform 0.508 m rod, m D^2 / 12 = 0.0026, plus 0.0004 for the rotor), entered as
    0.0022127 slug ft^2. With the motor's torque-speed slope K_Q K_V / R = 0.103 N m s it sets
    how fast the propeller follows the voltage: 0.03 s.
  * No Mach correction (helical tip Mach 0.5 at 6300 rpm), no P-factor.
-->
<propeller name="Aerosonde 20 in fixed-pitch propeller (Beard and McLain, updated propulsion model)">
  <ixx unit="SLUG*FT2"> 0.0022127 </ixx>
  <diameter unit="IN"> 20.0 </diameter>
  <numblades> 2 </numblades>
  <gearratio> 1.0 </gearratio>
  <table name="C_THRUST" type="internal">
    <tableData>
      0.000   0.093570
      0.025   0.091992
      0.050   0.090278
      0.075   0.088430
      0.100   0.086447
      0.125   0.084329
      0.150   0.082076
      0.175   0.079689
      0.200   0.077166
      0.225   0.074509
      0.250   0.071716
      0.275   0.068789
      0.300   0.065727
      0.325   0.062530
      0.350   0.059198
      0.375   0.055732
      0.400   0.052130
      0.425   0.048394
      0.450   0.044522
      0.475   0.040516
      0.500   0.036375
      0.525   0.032099
      0.550   0.027688
      0.575   0.023143
      0.600   0.018462
      0.625   0.013647
      0.650   0.008696
      0.675   0.003611
      0.700  -0.001609
      0.725  -0.006964
      0.750  -0.012454
      0.775  -0.018078
      0.800  -0.023838
      0.825  -0.029732
      0.850  -0.035762
      0.875  -0.041926
      0.900  -0.048225
      0.925  -0.054659
      0.950  -0.061228
      0.975  -0.067931
      1.000  -0.074770
      1.025  -0.081743
      1.050  -0.088852
      1.075  -0.096095
      1.100  -0.103473
      1.125  -0.110986
      1.150  -0.118634
      1.175  -0.126416
      1.200  -0.134334
    </tableData>
  </table>
  <table name="C_POWER" type="internal">
    <tableData>
      0.000   0.032861
      0.025   0.033576
      0.050   0.034161
      0.075   0.034615
      0.100   0.034938
      0.125   0.035131
      0.150   0.035193
      0.175   0.035124
      0.200   0.034924
      0.225   0.034594
      0.250   0.034133
      0.275   0.033542
      0.300   0.032820
      0.325   0.031967
      0.350   0.030983
      0.375   0.029869
      0.400   0.028624
      0.425   0.027248
      0.450   0.025742
      0.475   0.024104
      0.500   0.022337
      0.525   0.020438
      0.550   0.018409
      0.575   0.016249
      0.600   0.013959
      0.625   0.011537
      0.650   0.008986
      0.675   0.006303
      0.700   0.003490
      0.725   0.000546
      0.750  -0.002529
      0.775  -0.005734
      0.800  -0.009070
      0.825  -0.012537
      0.850  -0.016135
      0.875  -0.019863
      0.900  -0.023722
      0.925  -0.027711
      0.950  -0.031831
      0.975  -0.036082
      1.000  -0.040464
      1.025  -0.044976
      1.050  -0.049619
      1.075  -0.054393
      1.100  -0.059297
      1.125  -0.064332
      1.150  -0.069498
      1.175  -0.074794
      1.200  -0.080221
    </tableData>
  </table>
</propeller>
