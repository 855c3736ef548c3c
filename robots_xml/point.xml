<!-- Holonomic disc robot, the robot of the paper's completeness guarantees (Sec. 3.4).
     Radius 0.2 m as specified for sharp-mj; it is an abstract robot, so mass and speed are chosen,
     not taken from a datasheet: 5 kg, top speed 2 m/s per axis. Configuration (x, y). -->
<mujoco model="point">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast"/>
  <visual>
    <quality shadowsize="0" offsamples="0"/>
  </visual>
  <default>
    <default class="point">
      <geom contype="2" conaffinity="1" rgba="0.85 0.35 0.15 1"/>
      <joint damping="0" armature="0.01"/>
    </default>
  </default>
  <worldbody>
    <body name="point" pos="0 0 0.15" childclass="point">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <!-- 0.1 m half-height; the disc floats 5 cm above the floor, so only walls touch it. -->
      <geom name="point_disc" type="cylinder" size="0.2 0.1" mass="5"/>
      <geom name="point_heading" type="box" size="0.1 0.02 0.005" pos="0.1 0 0.1" mass="0"
            contype="0" conaffinity="0" rgba="1 1 1 1"/>
      <site name="point_center" pos="0 0 0" size="0.02"/>
    </body>
  </worldbody>
  <actuator>
    <!-- Velocity servos; the default controller sets their set-points. -->
    <velocity name="vx" joint="x" kv="400" ctrlrange="-2 2"/>
    <velocity name="vy" joint="y" kv="400" ctrlrange="-2 2"/>
  </actuator>
</mujoco>
