<?xml version="1.0"?>
<!--
  Standard VTOL quadplane of the 4 kg / 2 m class written for this project.
  Frames: structural x aft from the nose, y right, z up (metres). Moment coefficients are taken
  about the CG (AERORP = CG). Control inputs (all normalized, see README):
    fcs/aileron-cmd-norm, fcs/elevator-cmd-norm, fcs/rudder-cmd-norm in [-1, 1], positive values
      give a positive body moment (roll right, pitch up, yaw right);
    fcs/throttle-cmd-norm[0..3] lift rotors (PX4 quad-X order: front-right, rear-left, front-left,
      rear-right), fcs/throttle-cmd-norm[4] pusher, each in [0, 1].
  Coefficients are derived in derive.py from textbook relations; the README lists them.
-->
<fdm_config name="quadplane" version="2.0" release="BETA">

  <fileheader>
    <author>dngvf project</author>
    <description>Standard VTOL quadplane: 4 lift rotors, 1 pusher, conventional tail.</description>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 0.50 </wingarea>
    <wingspan unit="M"> 2.00 </wingspan>
    <chord unit="M"> 0.25 </chord>
    <htailarea unit="M2"> 0.0865 </htailarea>
    <htailarm unit="M"> 0.65 </htailarm>
    <vtailarea unit="M2"> 0.0615 </vtailarea>
    <vtailarm unit="M"> 0.65 </vtailarm>
    <location name="AERORP" unit="M"> <x> 0.40 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
    <location name="EYEPOINT" unit="M"> <x> 0.40 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
    <location name="VRP" unit="M"> <x> 0.40 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
  </metrics>

  <mass_balance>
    <!-- lumped-mass estimate: wing 0.6 kg, booms + lift motors 4 x 0.25 kg at (+-0.45, +-0.40) m,
         fuselage with battery 1.6 kg over 1.1 m, tail 0.2 kg at 0.65 m, pusher 0.3 kg -->
    <ixx unit="KG*M2"> 0.32 </ixx>
    <iyy unit="KG*M2"> 0.35 </iyy>
    <izz unit="KG*M2"> 0.62 </izz>
    <ixy unit="KG*M2"> 0.0 </ixy>
    <ixz unit="KG*M2"> 0.0 </ixz>
    <iyz unit="KG*M2"> 0.0 </iyz>
    <emptywt unit="KG"> 4.0 </emptywt>
    <location name="CG" unit="M"> <x> 0.40 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
  </mass_balance>

  <ground_reactions>
    <!-- four skid feet under the motor booms; high rolling friction because they are skids -->
    <contact type="BOGEY" name="FOOT_FR">
      <location unit="M"> <x> -0.05 </x> <y> 0.40 </y> <z> -0.20 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.5 </rolling_friction>
      <spring_coeff unit="N/M"> 2000 </spring_coeff> <damping_coeff unit="N/M/SEC"> 60 </damping_coeff>
      <max_steer unit="DEG"> 0 </max_steer> <brake_group> NONE </brake_group> <retractable> 0 </retractable>
    </contact>
    <contact type="BOGEY" name="FOOT_RL">
      <location unit="M"> <x> 0.85 </x> <y> -0.40 </y> <z> -0.20 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.5 </rolling_friction>
      <spring_coeff unit="N/M"> 2000 </spring_coeff> <damping_coeff unit="N/M/SEC"> 60 </damping_coeff>
      <max_steer unit="DEG"> 0 </max_steer> <brake_group> NONE </brake_group> <retractable> 0 </retractable>
    </contact>
    <contact type="BOGEY" name="FOOT_FL">
      <location unit="M"> <x> -0.05 </x> <y> -0.40 </y> <z> -0.20 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.5 </rolling_friction>
      <spring_coeff unit="N/M"> 2000 </spring_coeff> <damping_coeff unit="N/M/SEC"> 60 </damping_coeff>
      <max_steer unit="DEG"> 0 </max_steer> <brake_group> NONE </brake_group> <retractable> 0 </retractable>
    </contact>
    <contact type="BOGEY" name="FOOT_RR">
      <location unit="M"> <x> 0.85 </x> <y> 0.40 </y> <z> -0.20 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.5 </rolling_friction>
      <spring_coeff unit="N/M"> 2000 </spring_coeff> <damping_coeff unit="N/M/SEC"> 60 </damping_coeff>
      <max_steer unit="DEG"> 0 </max_steer> <brake_group> NONE </brake_group> <retractable> 0 </retractable>
    </contact>
    <!-- structure points so a bad landing does not sink the airframe into the ground -->
    <contact type="STRUCTURE" name="NOSE">
      <location unit="M"> <x> 0.0 </x> <y> 0.0 </y> <z> -0.06 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 4000 </spring_coeff> <damping_coeff unit="N/M/SEC"> 100 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="TAIL">
      <location unit="M"> <x> 1.10 </x> <y> 0.0 </y> <z> -0.05 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 4000 </spring_coeff> <damping_coeff unit="N/M/SEC"> 100 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="LEFT_TIP">
      <location unit="M"> <x> 0.40 </x> <y> -1.00 </y> <z> 0.0 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 4000 </spring_coeff> <damping_coeff unit="N/M/SEC"> 100 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_TIP">
      <location unit="M"> <x> 0.40 </x> <y> 1.00 </y> <z> 0.0 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 4000 </spring_coeff> <damping_coeff unit="N/M/SEC"> 100 </damping_coeff>
    </contact>
  </ground_reactions>

  <propulsion>
    <!-- lift rotors: orient pitch 90 puts the thrust along body -Z; sense alternates so that
         rotors 0 and 1 spin counter-clockwise seen from above (their reaction yaws the nose right) -->
    <engine file="lift_motor" name="lift_fr">
      <thruster file="lift_prop">
        <location unit="M"> <x> -0.05 </x> <y> 0.40 </y> <z> 0.06 </z> </location>
        <orient unit="DEG"> <roll> 0 </roll> <pitch> 90 </pitch> <yaw> 0 </yaw> </orient>
        <sense> 1 </sense>
        <p_factor> 0 </p_factor>
      </thruster>
    </engine>
    <engine file="lift_motor" name="lift_rl">
      <thruster file="lift_prop">
        <location unit="M"> <x> 0.85 </x> <y> -0.40 </y> <z> 0.06 </z> </location>
        <orient unit="DEG"> <roll> 0 </roll> <pitch> 90 </pitch> <yaw> 0 </yaw> </orient>
        <sense> 1 </sense>
        <p_factor> 0 </p_factor>
      </thruster>
    </engine>
    <engine file="lift_motor" name="lift_fl">
      <thruster file="lift_prop">
        <location unit="M"> <x> -0.05 </x> <y> -0.40 </y> <z> 0.06 </z> </location>
        <orient unit="DEG"> <roll> 0 </roll> <pitch> 90 </pitch> <yaw> 0 </yaw> </orient>
        <sense> -1 </sense>
        <p_factor> 0 </p_factor>
      </thruster>
    </engine>
    <engine file="lift_motor" name="lift_rr">
      <thruster file="lift_prop">
        <location unit="M"> <x> 0.85 </x> <y> 0.40 </y> <z> 0.06 </z> </location>
        <orient unit="DEG"> <roll> 0 </roll> <pitch> 90 </pitch> <yaw> 0 </yaw> </orient>
        <sense> -1 </sense>
        <p_factor> 0 </p_factor>
      </thruster>
    </engine>
    <!-- pusher on the fuselage tail, thrust line through the CG -->
    <engine file="pusher_motor" name="pusher">
      <thruster file="pusher_prop">
        <location unit="M"> <x> 1.10 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
        <orient unit="DEG"> <roll> 0 </roll> <pitch> 0 </pitch> <yaw> 0 </yaw> </orient>
        <sense> 1 </sense>
        <p_factor> 0 </p_factor>
      </thruster>
    </engine>
  </propulsion>

  <flight_control name="quadplane pass-through">
    <!-- surfaces: normalized command -> deflection (rad), sign: positive = positive body moment -->
    <channel name="surfaces">
      <pure_gain name="fcs/aileron-pos-rad">
        <input> fcs/aileron-cmd-norm </input>
        <gain> 0.349 </gain>
        <clipto> <min> -0.349 </min> <max> 0.349 </max> </clipto>
      </pure_gain>
      <pure_gain name="fcs/elevator-pos-rad">
        <input> fcs/elevator-cmd-norm </input>
        <gain> 0.349 </gain>
        <clipto> <min> -0.349 </min> <max> 0.349 </max> </clipto>
      </pure_gain>
      <pure_gain name="fcs/rudder-pos-rad">
        <input> fcs/rudder-cmd-norm </input>
        <gain> 0.436 </gain>
        <clipto> <min> -0.436 </min> <max> 0.436 </max> </clipto>
      </pure_gain>
    </channel>
    <!-- ESCs: command -> motor voltage fraction (brushless_dc_motor: V = maxvolts x throttle),
         clipped to [0, 1]; steady rpm is close to linear in it, static thrust close to quadratic -->
    <channel name="escs">
      <pure_gain name="esc0">
        <input> fcs/throttle-cmd-norm[0] </input> <gain> 1 </gain>
        <clipto> <min> 0 </min> <max> 1 </max> </clipto>
        <output> fcs/throttle-pos-norm[0] </output>
      </pure_gain>
      <pure_gain name="esc1">
        <input> fcs/throttle-cmd-norm[1] </input> <gain> 1 </gain>
        <clipto> <min> 0 </min> <max> 1 </max> </clipto>
        <output> fcs/throttle-pos-norm[1] </output>
      </pure_gain>
      <pure_gain name="esc2">
        <input> fcs/throttle-cmd-norm[2] </input> <gain> 1 </gain>
        <clipto> <min> 0 </min> <max> 1 </max> </clipto>
        <output> fcs/throttle-pos-norm[2] </output>
      </pure_gain>
      <pure_gain name="esc3">
        <input> fcs/throttle-cmd-norm[3] </input> <gain> 1 </gain>
        <clipto> <min> 0 </min> <max> 1 </max> </clipto>
        <output> fcs/throttle-pos-norm[3] </output>
      </pure_gain>
      <pure_gain name="esc4">
        <input> fcs/throttle-cmd-norm[4] </input> <gain> 1 </gain>
        <clipto> <min> 0 </min> <max> 1 </max> </clipto>
        <output> fcs/throttle-pos-norm[4] </output>
      </pure_gain>
    </channel>
  </flight_control>

  <aerodynamics>
    <function name="aero/function/CL-wing">
      <description>Lift coefficient of wing + tail vs alpha (attached, stall, flat plate)</description>
      <table>
        <independentVar lookup="row"> aero/alpha-rad </independentVar>
        <tableData>
             -3.1416    0.0000
             -2.9671    0.2223
             -2.7925    0.4178
             -2.6180    0.5629
             -2.4435    0.6401
             -2.2689    0.6401
             -2.0944    0.5629
             -1.9199    0.4178
             -1.7453    0.2223
             -1.5708   -0.0000
             -1.3963   -0.2223
             -1.2217   -0.4178
             -1.0472   -0.5629
             -0.8727   -0.6401
             -0.6981   -0.6401
             -0.5236   -0.5629
             -0.5061   -0.5512
             -0.4887   -0.5389
             -0.4712   -0.5259
             -0.4538   -0.5213
             -0.4363   -0.5265
             -0.4189   -0.5317
             -0.4014   -0.5369
             -0.3840   -0.5421
             -0.3665   -0.5473
             -0.3491   -0.5525
             -0.3316   -0.5577
             -0.3142   -0.5629
             -0.2967   -0.5681
             -0.2793   -0.5733
             -0.2618   -0.6029
             -0.2443   -0.6589
             -0.2269   -0.7149
             -0.2094   -0.7709
             -0.2004   -0.8000
             -0.1920   -0.7558
             -0.1745   -0.6637
             -0.1571   -0.5717
             -0.1396   -0.4796
             -0.1222   -0.3875
             -0.1047   -0.2955
             -0.0873   -0.2034
             -0.0698   -0.1114
             -0.0524   -0.0193
             -0.0349    0.0728
             -0.0175    0.1648
              0.0000    0.2569
              0.0175    0.3489
              0.0349    0.4410
              0.0524    0.5330
              0.0698    0.6251
              0.0873    0.7172
              0.1047    0.8092
              0.1222    0.9013
              0.1396    0.9933
              0.1571    1.0854
              0.1745    1.1774
              0.1788    1.2000
              0.1920    1.1366
              0.2094    1.0526
              0.2269    0.9686
              0.2443    0.8846
              0.2618    0.8391
              0.2793    0.8062
              0.2967    0.7732
              0.3142    0.7403
              0.3316    0.7073
              0.3491    0.6743
              0.3665    0.6414
              0.3840    0.6084
              0.4014    0.5755
              0.4189    0.5425
              0.4363    0.5096
              0.4538    0.5122
              0.4712    0.5259
              0.4887    0.5389
              0.5061    0.5512
              0.5236    0.5629
              0.6981    0.6401
              0.8727    0.6401
              1.0472    0.5629
              1.2217    0.4178
              1.3963    0.2223
              1.5708    0.0000
              1.7453   -0.2223
              1.9199   -0.4178
              2.0944   -0.5629
              2.2689   -0.6401
              2.4435   -0.6401
              2.6180   -0.5629
              2.7925   -0.4178
              2.9671   -0.2223
              3.1416   -0.0000
        </tableData>
      </table>
    </function>

    <axis name="DRAG">
      <function name="aero/force/CD_alpha">
        <description>Parasitic + induced drag (polar), flat-plate drag past the stall</description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <table>
            <independentVar lookup="row"> aero/alpha-rad </independentVar>
            <tableData>
             -3.1416    0.0460
             -2.9671    0.0876
             -2.7925    0.2066
             -2.6180    0.3866
             -2.4435    0.6032
             -2.2689    0.8290
             -2.0944    1.0366
             -1.9199    1.2025
             -1.7453    1.3092
             -1.5708    1.3460
             -1.3963    1.3092
             -1.2217    1.2025
             -1.0472    1.0366
             -0.8727    0.8290
             -0.6981    0.6032
             -0.5236    0.3866
             -0.5061    0.3665
             -0.4887    0.3468
             -0.4712    0.3275
             -0.4538    0.3012
             -0.4363    0.2689
             -0.4189    0.2394
             -0.4014    0.2126
             -0.3840    0.1884
             -0.3665    0.1667
             -0.3491    0.1474
             -0.3316    0.1303
             -0.3142    0.1155
             -0.2967    0.1027
             -0.2793    0.0919
             -0.2618    0.0843
             -0.2443    0.0801
             -0.2269    0.0778
             -0.2094    0.0771
             -0.2004    0.0774
             -0.1920    0.0740
             -0.1745    0.0676
             -0.1571    0.0620
             -0.1396    0.0573
             -0.1222    0.0534
             -0.1047    0.0503
             -0.0873    0.0480
             -0.0698    0.0466
             -0.0524    0.0460
             -0.0349    0.0463
             -0.0175    0.0473
              0.0000    0.0492
              0.0175    0.0520
              0.0349    0.0555
              0.0524    0.0599
              0.0698    0.0652
              0.0873    0.0712
              0.1047    0.0781
              0.1222    0.0859
              0.1396    0.0944
              0.1571    0.1038
              0.1745    0.1141
              0.1788    0.1167
              0.1920    0.1118
              0.2094    0.1070
              0.2269    0.1041
              0.2443    0.1035
              0.2618    0.1082
              0.2793    0.1158
              0.2967    0.1254
              0.3142    0.1371
              0.3316    0.1510
              0.3491    0.1672
              0.3665    0.1859
              0.3840    0.2071
              0.4014    0.2310
              0.4189    0.2577
              0.4363    0.2871
              0.4538    0.3087
              0.4712    0.3275
              0.4887    0.3468
              0.5061    0.3665
              0.5236    0.3866
              0.6981    0.6032
              0.8727    0.8290
              1.0472    1.0366
              1.2217    1.2025
              1.3963    1.3092
              1.5708    1.3460
              1.7453    1.3092
              1.9199    1.2025
              2.0944    1.0366
              2.2689    0.8290
              2.4435    0.6032
              2.6180    0.3866
              2.7925    0.2066
              2.9671    0.0876
              3.1416    0.0460
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/CD_beta2">
        <description>Sideslip drag of fuselage and vertical tail</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> aero/beta-rad </property> <property> aero/beta-rad </property>
          <value> 0.15 </value>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/force/CY_beta">
        <description>Side force due to sideslip</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <sin> <property> aero/beta-rad </property> </sin>
          <value> -0.30 </value>
        </product>
      </function>
      <function name="aero/force/CY_dr">
        <description>Side force due to rudder</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> fcs/rudder-pos-rad </property>
          <value> -0.116 </value>
        </product>
      </function>
    </axis>

    <axis name="LIFT">
      <function name="aero/force/CL_alpha">
        <description>Lift due to alpha</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> aero/function/CL-wing </property>
        </product>
      </function>
      <function name="aero/force/CL_de">
        <description>Lift due to elevator (trailing edge up lowers tail lift)</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> fcs/elevator-pos-rad </property>
          <value> -0.272 </value>
        </product>
      </function>
      <function name="aero/force/CL_q">
        <description>Lift due to pitch rate (tail)</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> aero/ci2vel </property> <property> velocities/q-aero-rad_sec </property>
          <value> 3.15 </value>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/Cl_beta">
        <description>Dihedral effect (3 deg dihedral + vertical tail)</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> metrics/bw-ft </property>
          <sin> <property> aero/beta-rad </property> </sin>
          <value> -0.08 </value>
        </product>
      </function>
      <function name="aero/moment/Cl_p">
        <description>Roll damping</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> metrics/bw-ft </property>
          <property> aero/bi2vel </property> <property> velocities/p-aero-rad_sec </property>
          <value> -0.60 </value>
        </product>
      </function>
      <function name="aero/moment/Cl_r">
        <description>Roll due to yaw rate: CL/4 (strip theory)</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> metrics/bw-ft </property>
          <property> aero/bi2vel </property> <property> velocities/r-aero-rad_sec </property>
          <property> aero/function/CL-wing </property>
          <value> 0.25 </value>
        </product>
      </function>
      <function name="aero/moment/Cl_da">
        <description>Roll due to aileron</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> metrics/bw-ft </property>
          <property> fcs/aileron-pos-rad </property>
          <value> 0.30 </value>
        </product>
      </function>
      <function name="aero/moment/Cl_dr">
        <description>Roll due to rudder (fin above the roll axis)</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> metrics/bw-ft </property>
          <property> fcs/rudder-pos-rad </property>
          <value> -0.0105 </value>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/Cm_0">
        <description>Zero-alpha pitching moment: wing Cm_ac plus tail incidence</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> metrics/cbarw-ft </property>
          <value> 0.035 </value>
        </product>
      </function>
      <function name="aero/moment/Cm_alpha">
        <description>Static stability: -CL_alpha x static margin, as sin(alpha) for all angles</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> metrics/cbarw-ft </property>
          <sin> <property> aero/alpha-rad </property> </sin>
          <value> -0.633 </value>
        </product>
      </function>
      <function name="aero/moment/Cm_de">
        <description>Pitch due to elevator</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> metrics/cbarw-ft </property>
          <property> fcs/elevator-pos-rad </property>
          <value> 0.708 </value>
        </product>
      </function>
      <function name="aero/moment/Cm_q">
        <description>Pitch damping (tail)</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> metrics/cbarw-ft </property>
          <property> aero/ci2vel </property> <property> velocities/q-aero-rad_sec </property>
          <value> -8.18 </value>
        </product>
      </function>
      <function name="aero/moment/Cm_adot">
        <description>Pitch due to alpha rate (downwash lag)</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> metrics/cbarw-ft </property>
          <property> aero/ci2vel </property> <property> aero/alphadot-rad_sec </property>
          <value> -3.19 </value>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/Cn_beta">
        <description>Weathercock stability (fin minus fuselage)</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> metrics/bw-ft </property>
          <sin> <property> aero/beta-rad </property> </sin>
          <value> 0.06 </value>
        </product>
      </function>
      <function name="aero/moment/Cn_r">
        <description>Yaw damping (fin + wing)</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> metrics/bw-ft </property>
          <property> aero/bi2vel </property> <property> velocities/r-aero-rad_sec </property>
          <value> -0.065 </value>
        </product>
      </function>
      <function name="aero/moment/Cn_p">
        <description>Yaw due to roll rate: -CL/8 (strip theory)</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> metrics/bw-ft </property>
          <property> aero/bi2vel </property> <property> velocities/p-aero-rad_sec </property>
          <property> aero/function/CL-wing </property>
          <value> -0.125 </value>
        </product>
      </function>
      <function name="aero/moment/Cn_da">
        <description>Adverse yaw due to aileron: -0.17 CL Cl_da</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> metrics/bw-ft </property>
          <property> fcs/aileron-pos-rad </property>
          <property> aero/function/CL-wing </property>
          <value> -0.051 </value>
        </product>
      </function>
      <function name="aero/moment/Cn_dr">
        <description>Yaw due to rudder</description>
        <product>
          <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property>
          <property> metrics/bw-ft </property>
          <property> fcs/rudder-pos-rad </property>
          <value> 0.0377 </value>
        </product>
      </function>
    </axis>
  </aerodynamics>

</fdm_config>
