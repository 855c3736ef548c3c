<!-- AgileX Limo-like car in Ackermann mode, primitive geometry only.
     Sources:
       [SPEC] AgileX Robotics, LIMO user manual, specification table (as recalled, not re-read):
              322 x 220 x 251 mm, 4.2 kg,
              wheelbase 200 mm, front/rear track 175 mm, ground clearance 24 mm, max speed 1 m/s,
              minimum turning radius 0.4 m (Ackermann mode), four hub-motor wheels.
       [URDF] limo_description/urdf/limo_ackerman.xacro and limo_steering_hinge.xacro (AgileX):
              wheel radius 0.045 m, wheel width 0.045 m, wheelbase 0.2 m, steering hinge limit
              +-0.523598767 rad (30 deg), steering effort 5 N m.
     Frame: the chassis body origin lies midway between the two axles at axle height, i.e. one
     wheel radius (0.045 m) above the floor when the wheels just touch it. Configuration
     (x, y, yaw) of that origin. With the 30 deg limit on the inner front wheel the tightest turn
     has radius 0.0875 + 0.2 / tan(30 deg) = 0.434 m at the rear-axle centre (0.4 m in [SPEC]). -->
<mujoco model="limo">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" cone="elliptic"/>
  <visual>
    <quality shadowsize="0" offsamples="0"/>
  </visual>
  <default>
    <default class="limo">
      <geom contype="2" conaffinity="1" rgba="0.2 0.22 0.25 1"/>
      <default class="limo_wheel">
        <!-- Rubber tyre: friction 0.8 (an approximation); priority 1 makes the wheel's own
             friction win over the floor's. Mass 0.25 kg per wheel is an approximation (the URDF
             masses add up to more than the 4.2 kg of [SPEC]). -->
        <geom type="cylinder" size="0.045 0.0225" zaxis="0 1 0" mass="0.25" priority="1"
              friction="0.8 0.005 0.0001" condim="3" rgba="0.08 0.08 0.08 1"/>
        <!-- armature: reflected hub-motor inertia (an approximation). -->
        <joint type="hinge" axis="0 1 0" damping="0.002" armature="0.002"/>
      </default>
      <default class="limo_steer">
        <!-- Steering hinge with the +-30 deg limit of [URDF]; armature: servo gearing, an
             approximation. -->
        <joint type="hinge" axis="0 0 1" range="-0.523598767 0.523598767" damping="0.01"
               armature="0.001"/>
      </default>
      <default class="limo_visual">
        <geom contype="0" conaffinity="0"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="limo" pos="0 0 0.045" childclass="limo">
      <freejoint name="limo_root"/>
      <!-- Lower chassis between the wheels: full 0.322 m length [SPEC], 0.13 m wide (the gap
           between wheels, 0.175 - 0.045 m), from the 24 mm ground clearance [SPEC] up to 0.13 m.
           Masses of the three chassis geoms split the 4.2 kg of [SPEC] minus wheels and knuckles
           (3.1 kg) by an estimate of where the battery and electronics sit (approximation). -->
      <geom name="limo_chassis" type="box" size="0.161 0.065 0.053" pos="0 0 0.032" mass="2.0"/>
      <!-- Shell over the wheels: the 0.22 m width of [SPEC], from 0.095 m to 0.16 m above the
           floor (approximation of the body shape). -->
      <geom name="limo_shell" type="box" size="0.15 0.11 0.0325" pos="0 0 0.0825" mass="0.8"/>
      <!-- Sensor mast (lidar and depth camera) up to the 0.251 m height of [SPEC]. -->
      <geom name="limo_mast" type="cylinder" size="0.035 0.0455" pos="0.06 0 0.1605" mass="0.3"/>
      <geom name="limo_heading" class="limo_visual" type="box" size="0.05 0.015 0.002"
            pos="0.09 0 0.117" mass="0" rgba="1 1 1 1"/>
      <site name="limo_center" pos="0 0 0" size="0.01"/>
      <camera name="limo_chase" pos="-0.9 0 0.6" xyaxes="0 -1 0 0.5 0 0.866" fovy="60"/>
      <!-- Front axle at +wheelbase/2, track 0.175 m [SPEC]. The knuckle carries the steering
           hinge; its small mass (0.05 kg, approximation) sits in a visual-only sphere. -->
      <body name="limo_front_left_knuckle" pos="0.1 0.0875 0">
        <joint name="limo_front_left_steer" class="limo_steer"/>
        <geom name="limo_front_left_knuckle" class="limo_visual" type="sphere" size="0.01"
              mass="0.05"/>
        <body name="limo_front_left_wheel">
          <joint name="limo_front_left_wheel" class="limo_wheel"/>
          <geom name="limo_front_left_wheel" class="limo_wheel"/>
        </body>
      </body>
      <body name="limo_front_right_knuckle" pos="0.1 -0.0875 0">
        <joint name="limo_front_right_steer" class="limo_steer"/>
        <geom name="limo_front_right_knuckle" class="limo_visual" type="sphere" size="0.01"
              mass="0.05"/>
        <body name="limo_front_right_wheel">
          <joint name="limo_front_right_wheel" class="limo_wheel"/>
          <geom name="limo_front_right_wheel" class="limo_wheel"/>
        </body>
      </body>
      <body name="limo_rear_left_wheel" pos="-0.1 0.0875 0">
        <joint name="limo_rear_left_wheel" class="limo_wheel"/>
        <geom name="limo_rear_left_wheel" class="limo_wheel"/>
      </body>
      <body name="limo_rear_right_wheel" pos="-0.1 -0.0875 0">
        <joint name="limo_rear_right_wheel" class="limo_wheel"/>
        <geom name="limo_rear_right_wheel" class="limo_wheel"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- Steering servos [rad]: ctrlrange and forcerange from the [URDF] limit and effort; kp and
         kv (critically damped, ~0.1 s for a full swing) are approximations. -->
    <position name="limo_front_left_steer" joint="limo_front_left_steer" kp="20" kv="0.3"
              ctrlrange="-0.523598767 0.523598767" forcerange="-5 5"/>
    <position name="limo_front_right_steer" joint="limo_front_right_steer" kp="20" kv="0.3"
              ctrlrange="-0.523598767 0.523598767" forcerange="-5 5"/>
    <!-- Hub-motor velocity servos [rad/s]: ctrlrange 1 m/s [SPEC] / 0.045 m = 22.22 rad/s.
         forcerange 0.5 N m (an approximation, above the 0.37 N m at which a wheel carrying a
         quarter of the weight slips at friction 0.8); kv is an approximation. -->
    <velocity name="limo_front_left_wheel" joint="limo_front_left_wheel" kv="0.2"
              ctrlrange="-22.22 22.22" forcerange="-0.5 0.5"/>
    <velocity name="limo_front_right_wheel" joint="limo_front_right_wheel" kv="0.2"
              ctrlrange="-22.22 22.22" forcerange="-0.5 0.5"/>
    <velocity name="limo_rear_left_wheel" joint="limo_rear_left_wheel" kv="0.2"
              ctrlrange="-22.22 22.22" forcerange="-0.5 0.5"/>
    <velocity name="limo_rear_right_wheel" joint="limo_rear_right_wheel" kv="0.2"
              ctrlrange="-22.22 22.22" forcerange="-0.5 0.5"/>
  </actuator>
</mujoco>
