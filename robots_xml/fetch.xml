<!-- Fetch-like 8-DOF manipulator: torso lift + 7-DOF arm on a static mobile base.
     Primitive geometry only. Kinematics, joint limits, velocity limits, efforts and masses are the
     public fetch_ros/fetch_description URDF values (fetch.urdf), as recalled; the file itself was
     not at hand to check them against:
       base_link -> torso_lift_joint   (-0.086875, 0, 0.37743), prismatic z, 0 .. 0.38615 m, 0.1 m/s
       torso_lift_link -> shoulder_pan (0.119525, 0, 0.34858), z, +-1.6056 rad, 1.256 rad/s
       -> shoulder_lift  (0.117, 0, 0.06),  y, -1.221 .. 1.518 rad, 1.454 rad/s
       -> upperarm_roll  (0.219, 0, 0),     x, continuous,            1.571 rad/s
       -> elbow_flex     (0.133, 0, 0),     y, +-2.251 rad,           1.521 rad/s
       -> forearm_roll   (0.197, 0, 0),     x, continuous,            1.571 rad/s
       -> wrist_flex     (0.1245, 0, 0),    y, +-2.16 rad,            2.268 rad/s
       -> wrist_roll     (0.1385, 0, 0),    x, continuous,            2.268 rad/s
       -> gripper_axis   (0.16645, 0, 0),   fixed
     The three continuous roll joints get limits of +-pi here (a choice, not a URDF value) so that
     every configuration DOF is bounded. Link shapes (radii, box sizes) approximate the meshes from
     photos and drawings of the robot, and the inertias are rough values for those shapes; they
     are not URDF values (the masses are). The base has no wheel joints: it is a static body. The
     head is a static box on the torso (no head joints). The end-effector site "ee" sits at the
     fingertips, 0.03 m beyond gripper_link on the gripper axis.
     Contact: every robot geom uses contype=6 conaffinity=5 (robot bits plus the self-collision bit
     4, see sharp_mj/robot.py), so the arm can hit the base, the torso, the head and itself. -->
<mujoco model="fetch">
  <compiler angle="radian" autolimits="true"/>
  <!-- 5 ms steps; position servos stay stable because kv is integrated implicitly. -->
  <option timestep="0.005" integrator="implicitfast"/>
  <visual>
    <quality shadowsize="0" offsamples="0"/>
  </visual>
  <default>
    <default class="fetch">
      <geom contype="6" conaffinity="5" rgba="0.85 0.85 0.85 1"/>
      <!-- Each joint's armature stands in for the reflected rotor inertia of its geared motor
           (chosen, not a URDF value); it keeps the servo response nearly the same over the
           workspace. -->
      <joint damping="0"/>
      <default class="arm_link">
        <geom type="capsule" rgba="0.3 0.45 0.75 1"/>
      </default>
      <default class="roll_link">
        <geom type="capsule" rgba="0.85 0.85 0.85 1"/>
      </default>
    </default>
  </default>
  <worldbody>
    <!-- Mobile base: URDF mass 70.13 kg; footprint radius ~0.28 m, top at the torso joint's
         height. -->
    <body name="base_link" pos="0 0 0" childclass="fetch">
      <inertial pos="-0.03 0 0.19" mass="70.13"
                diaginertia="1.8 1.9 2.2"/>
      <geom name="base_body" type="cylinder" size="0.28 0.16" pos="0 0 0.21"/>
      <geom name="base_bumper" type="cylinder" size="0.285 0.025" pos="0 0 0.06"
            rgba="0.2 0.2 0.2 1"/>
      <!-- Drive wheels at (0.0013, +-0.1874, 0.0553), radius 0.0613 (URDF); static here. -->
      <geom name="l_wheel" type="cylinder" size="0.0613 0.0125" pos="0.0013 0.1874 0.0553"
            euler="1.5708 0 0" rgba="0.1 0.1 0.1 1"/>
      <geom name="r_wheel" type="cylinder" size="0.0613 0.0125" pos="0.0013 -0.1874 0.0553"
            euler="1.5708 0 0" rgba="0.1 0.1 0.1 1"/>
      <!-- torso_fixed_link: the column the torso slides on, at the torso joint's (x, y). -->
      <geom name="torso_fixed" type="box" size="0.06 0.1 0.17" pos="-0.1 0 0.54"
            rgba="0.6 0.6 0.6 1"/>
      <body name="torso_lift_link" pos="-0.086875 0 0.37743" gravcomp="1">
        <inertial pos="-0.01 0 0.3" mass="10.78"
                  diaginertia="0.33 0.34 0.1"/>
        <!-- URDF: prismatic, 0 .. 0.38615 m, 0.1 m/s, effort 450 N. -->
        <joint name="torso_lift" type="slide" axis="0 0 1" range="0 0.38615" armature="5"/>
        <!-- Torso column: front face at x=0.055 leaves the shoulder room at full pan. -->
        <geom name="torso" type="box" size="0.09 0.125 0.3" pos="-0.035 0 0.3"/>
        <!-- Static head: head_pan_joint at (0.053125, 0, 0.603) (URDF); no head joints. -->
        <geom name="head" type="box" size="0.1 0.13 0.065" pos="0.09 0 0.67"
              rgba="0.25 0.25 0.25 1"/>
        <body name="shoulder_pan_link" pos="0.119525 0 0.34858" gravcomp="1">
          <inertial pos="0.06 0 0.03" mass="2.559"
                    diaginertia="0.009 0.027 0.028"/>
          <!-- URDF: +-1.6056 rad, 1.256 rad/s, effort 33.82 N m. -->
          <joint name="shoulder_pan" type="hinge" axis="0 0 1" range="-1.6056 1.6056" armature="3"/>
          <geom name="shoulder_pan_geom" class="arm_link" size="0.06"
                fromto="0 0 0 0.117 0 0.06"/>
          <body name="shoulder_lift_link" pos="0.117 0 0.06" gravcomp="1">
            <inertial pos="0.1 0 0" mass="2.661"
                      diaginertia="0.004 0.03 0.03"/>
            <!-- URDF: -1.221 .. 1.518 rad (positive lowers the arm), 1.454 rad/s, 131.76 N m. -->
            <joint name="shoulder_lift" type="hinge" axis="0 1 0"
                   range="-1.221 1.518" armature="3"/>
            <geom name="shoulder_lift_geom" class="arm_link" size="0.055"
                  fromto="0.03 0 0 0.219 0 0"/>
            <body name="upperarm_roll_link" pos="0.219 0 0" gravcomp="1">
              <inertial pos="0.07 0 0" mass="2.331"
                        diaginertia="0.004 0.011 0.011"/>
              <!-- URDF: continuous, 1.571 rad/s, 76.94 N m; limited to +-pi here. -->
              <joint name="upperarm_roll" type="hinge" axis="1 0 0"
                     range="-3.14159 3.14159" armature="1"/>
              <geom name="upperarm_roll_geom" class="roll_link" size="0.055"
                    fromto="0 0 0 0.133 0 0"/>
              <body name="elbow_flex_link" pos="0.133 0 0" gravcomp="1">
                <inertial pos="0.1 0 0" mass="2.13"
                          diaginertia="0.003 0.02 0.02"/>
                <!-- URDF: +-2.251 rad, 1.521 rad/s, 66.18 N m. -->
                <joint name="elbow_flex" type="hinge" axis="0 1 0"
                       range="-2.251 2.251" armature="1"/>
                <geom name="elbow_flex_geom" class="arm_link" size="0.05"
                      fromto="0.03 0 0 0.197 0 0"/>
                <body name="forearm_roll_link" pos="0.197 0 0" gravcomp="1">
                  <inertial pos="0.06 0 0" mass="1.656"
                            diaginertia="0.002 0.006 0.006"/>
                  <!-- URDF: continuous, 1.571 rad/s, 29.35 N m; limited to +-pi here. -->
                  <joint name="forearm_roll" type="hinge" axis="1 0 0"
                         range="-3.14159 3.14159" armature="0.2"/>
                  <geom name="forearm_roll_geom" class="roll_link" size="0.05"
                        fromto="0 0 0 0.1245 0 0"/>
                  <body name="wrist_flex_link" pos="0.1245 0 0" gravcomp="1">
                    <inertial pos="0.07 0 0" mass="1.725"
                              diaginertia="0.002 0.006 0.006"/>
                    <!-- URDF: +-2.16 rad, 2.268 rad/s, 25.7 N m. -->
                    <joint name="wrist_flex" type="hinge" axis="0 1 0"
                           range="-2.16 2.16" armature="0.2"/>
                    <geom name="wrist_flex_geom" class="arm_link" size="0.045"
                          fromto="0.03 0 0 0.1385 0 0"/>
                    <body name="wrist_roll_link" pos="0.1385 0 0" gravcomp="1">
                      <inertial pos="0.03 0 0" mass="0.135"
                                diaginertia="0.0001 0.0001 0.0001"/>
                      <!-- URDF: continuous, 2.268 rad/s, 7.36 N m; limited to +-pi here. -->
                      <joint name="wrist_roll" type="hinge" axis="1 0 0"
                             range="-3.14159 3.14159" armature="0.05"/>
                      <geom name="wrist_roll_geom" class="roll_link" size="0.045"
                            fromto="0 0 0 0.06 0 0"/>
                      <!-- gripper_axis (fixed) at (0.16645, 0, 0); gripper_link mass 1.5175 kg. -->
                      <body name="gripper_link" pos="0.16645 0 0" gravcomp="1">
                        <inertial pos="-0.06 0 0" mass="1.518"
                                  diaginertia="0.002 0.002 0.002"/>
                        <geom name="gripper_palm" type="box" size="0.05 0.06 0.035"
                              pos="-0.07 0 0" rgba="0.25 0.25 0.25 1"/>
                        <!-- Static fingers, open: ~0.1 m max opening (URDF finger range 0 .. 0.05
                             m each). -->
                        <geom name="l_gripper_finger" type="box" size="0.03 0.007 0.012"
                              pos="0.0 0.045 0" rgba="0.1 0.1 0.1 1"/>
                        <geom name="r_gripper_finger" type="box" size="0.03 0.007 0.012"
                              pos="0.0 -0.045 0" rgba="0.1 0.1 0.1 1"/>
                        <!-- The end effector: the fingertip plane, on the gripper axis. -->
                        <site name="ee" pos="0.03 0 0" size="0.01" rgba="1 0.2 0.2 1"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <!-- The torso slides inside the base and around the fixed column by design. -->
    <exclude name="exclude_base_torso" body1="base_link" body2="torso_lift_link"/>
  </contact>
  <actuator>
    <!-- Position servos on every configuration joint, critically damped at 60 rad/s for the
         joint's mean inertia I including armature (torso 30.5 kg; arm 5.7, 5.1, 1.4, 1.6, 0.26,
         0.31, 0.052 kg m^2, measured over random configurations): kp = 3600 I, kv = 120 I. A
         target one step bound away is reached within one control period (0.1 s), as the
         planner's transition model x' = x + u assumes. Torques are not limited to the URDF
         efforts (450 N; 33.8, 131.8, 76.9, 66.2, 29.4, 25.7, 7.4 N m): at those the real arm
         cannot reach its velocity limits within 0.1 s. -->
    <position name="torso_lift_servo" joint="torso_lift" kp="110000" kv="3660"
              ctrlrange="0 0.38615"/>
    <position name="shoulder_pan_servo" joint="shoulder_pan" kp="20500" kv="684"
              ctrlrange="-1.6056 1.6056"/>
    <position name="shoulder_lift_servo" joint="shoulder_lift" kp="18400" kv="612"
              ctrlrange="-1.221 1.518"/>
    <position name="upperarm_roll_servo" joint="upperarm_roll" kp="5040" kv="168"
              ctrlrange="-3.14159 3.14159"/>
    <position name="elbow_flex_servo" joint="elbow_flex" kp="5760" kv="192"
              ctrlrange="-2.251 2.251"/>
    <position name="forearm_roll_servo" joint="forearm_roll" kp="936" kv="31"
              ctrlrange="-3.14159 3.14159"/>
    <position name="wrist_flex_servo" joint="wrist_flex" kp="1116" kv="37"
              ctrlrange="-2.16 2.16"/>
    <position name="wrist_roll_servo" joint="wrist_roll" kp="187" kv="6.2"
              ctrlrange="-3.14159 3.14159"/>
  </actuator>
</mujoco>
