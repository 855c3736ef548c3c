<!-- ClearPath Husky A200-like 4-wheel skid-steer base, primitive geometry only.
     Sources:
       [DS]   Clearpath Robotics, Husky UGV datasheet (as recalled, not re-read): external dimensions
              990 x 670 x 390 mm,
              weight 50 kg, max speed 1.0 m/s, ground clearance 130 mm, 330 mm (13 in) wheels.
       [URDF] husky_description/urdf/husky.urdf.xacro and wheel.urdf.xacro (Clearpath, BSD):
              base box 0.9874 x 0.5709 x 0.2475 m, wheelbase 0.512 m, track 0.5708 m, wheel radius
              0.1651 m, wheel width 0.1143 m, wheel axle 0.03282 m above base_link, wheel mass
              2.637 kg with inertia (0.02467, 0.04411, 0.02467) kg m^2.
       [CTRL] husky_control/config/control.yaml (Clearpath, BSD): angular max_velocity 2.0 rad/s,
              linear max_acceleration 3.0 m/s^2, wheel_separation_multiplier 1.875.
     Frame: the chassis body origin is the centre of the bottom plate (URDF base_link), which sits
     0.1651 - 0.03282 = 0.13228 m above the floor when the wheels just touch it (the 130 mm ground
     clearance of [DS]). Configuration (x, y, yaw) of that origin. -->
<mujoco model="husky">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" cone="elliptic"/>
  <visual>
    <quality shadowsize="0" offsamples="0"/>
  </visual>
  <default>
    <default class="husky">
      <geom contype="2" conaffinity="1" rgba="0.95 0.75 0.1 1"/>
      <default class="husky_wheel">
        <!-- Wheel friction 0.6 (rubber on a smooth indoor floor; an approximation: [URDF] uses 1.0
             for Gazebo). MuJoCo takes the larger friction of the two geoms, so priority 1 makes
             the wheel's friction and condim win over the floor's 1.0. At 1.0 the scrubbing wheels
             chatter and the base turns at ~20 % of the kinematic yaw rate; at 0.6 it turns at ~40 %,
             closer to the ~53 % of the real robot (1 / wheel_separation_multiplier of [CTRL]). -->
        <geom type="cylinder" size="0.1651 0.05715" zaxis="0 1 0" mass="2.637" priority="1"
              friction="0.6 0.005 0.0001" condim="3" rgba="0.12 0.12 0.12 1"/>
        <!-- armature 0.2 kg m^2: reflected inertia of the motor and gearbox (an approximation); with
             the bare wheel inertia the scrubbing wheels stick-slip at a 5 ms step. -->
        <joint type="hinge" axis="0 1 0" damping="0.1" armature="0.2"/>
      </default>
      <default class="husky_visual">
        <geom contype="0" conaffinity="0" mass="0"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="husky" pos="0 0 0.13228" childclass="husky">
      <freejoint name="husky_root"/>
      <!-- Chassis as in the [URDF] collision model: a full-length lower half and a 4/5-length upper
           half of the 0.9874 x 0.5709 x 0.2475 m base box. Mass 50 kg [DS] minus the four 2.637 kg
           wheels [URDF] = 39.452 kg, split by volume (approximation). -->
      <geom name="husky_chassis_lower" type="box" size="0.4937 0.28545 0.061875" pos="0 0 0.061875"
            mass="21.918"/>
      <geom name="husky_chassis_upper" type="box" size="0.39496 0.28545 0.061875" pos="0 0 0.185625"
            mass="17.534"/>
      <!-- Bumpers bring the length to the 0.990 m of [DS]; their shape is an approximation. -->
      <geom name="husky_bumper_front" type="box" size="0.025 0.2 0.03" pos="0.470 0 0.09"
            mass="0"/>
      <geom name="husky_bumper_rear" type="box" size="0.025 0.2 0.03" pos="-0.470 0 0.09"
            mass="0"/>
      <!-- Top plate at 0.3900 m above the floor ([DS] height); visual only. -->
      <geom name="husky_top_plate" class="husky_visual" type="box" size="0.36 0.24 0.0025"
            pos="0 0 0.2575" rgba="0.15 0.15 0.15 1"/>
      <geom name="husky_heading" class="husky_visual" type="box" size="0.12 0.03 0.003"
            pos="0.22 0 0.2625" rgba="1 1 1 1"/>
      <site name="husky_center" pos="0 0 0" size="0.02"/>
      <camera name="husky_chase" pos="-2.2 0 1.4" xyaxes="0 -1 0 0.5 0 0.866" fovy="60"/>
      <!-- Wheels at (+-wheelbase/2, +-track/2, 0.03282) [URDF]; each hinge spins about +y so that
           a positive wheel speed rolls the robot forward. -->
      <body name="husky_front_left_wheel" pos="0.256 0.2854 0.03282">
        <joint name="husky_front_left_wheel" class="husky_wheel"/>
        <geom name="husky_front_left_wheel" class="husky_wheel"/>
      </body>
      <body name="husky_front_right_wheel" pos="0.256 -0.2854 0.03282">
        <joint name="husky_front_right_wheel" class="husky_wheel"/>
        <geom name="husky_front_right_wheel" class="husky_wheel"/>
      </body>
      <body name="husky_rear_left_wheel" pos="-0.256 0.2854 0.03282">
        <joint name="husky_rear_left_wheel" class="husky_wheel"/>
        <geom name="husky_rear_left_wheel" class="husky_wheel"/>
      </body>
      <body name="husky_rear_right_wheel" pos="-0.256 -0.2854 0.03282">
        <joint name="husky_rear_right_wheel" class="husky_wheel"/>
        <geom name="husky_rear_right_wheel" class="husky_wheel"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- Wheel velocity servos [rad/s]. ctrlrange: 1.0 m/s [DS] / 0.1651 m = 6.057 rad/s at the
         wheel. forcerange 40 N m per wheel is an approximation: well above the 12.2 N m that
         scrubbing at friction 0.6 under a quarter of the weight needs
         (0.6 * 0.25 * 50 kg * 9.81 m/s^2 * 0.1651 m); turning in place peaks at ~23 N m in
         MuJoCo because the scrubbing wheels hop. kv 40 N m s/rad: an approximation, stiff
         enough that a wheel holds its set-point within a few per cent under load. -->
    <velocity name="husky_front_left_wheel" joint="husky_front_left_wheel" kv="40"
              ctrlrange="-6.057 6.057" forcerange="-40 40"/>
    <velocity name="husky_front_right_wheel" joint="husky_front_right_wheel" kv="40"
              ctrlrange="-6.057 6.057" forcerange="-40 40"/>
    <velocity name="husky_rear_left_wheel" joint="husky_rear_left_wheel" kv="40"
              ctrlrange="-6.057 6.057" forcerange="-40 40"/>
    <velocity name="husky_rear_right_wheel" joint="husky_rear_right_wheel" kv="40"
              ctrlrange="-6.057 6.057" forcerange="-40 40"/>
  </actuator>
</mujoco>
