<mujoco model="rover">
  <!-- A four-wheeled rover built from primitives: a free-jointed box chassis on four sphere wheels.
       SI units (m, kg, s, rad). One throttle drives all four wheels through the fixed tendon
       "throttle" (equal torque on each wheel, like an open differential). The choices and the
       calibration of the gear are derived in models/README.md. -->
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="rover">
      <!-- The rover collides with the world (terrain, wall: conaffinity 1) but never with itself. -->
      <geom contype="1" conaffinity="0" condim="3" friction="1.5 0.005 0.0001"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" density="0"/>
      </default>
      <default class="wheel">
        <!-- Light solid wheels: rolling inertia adds only 4 * 0.4 * 0.1 kg = 0.16 kg of effective mass. -->
        <joint type="hinge" axis="0 1 0"/>
        <geom type="sphere" size="0.075" group="3" density="0"/>
        <default class="wheel_visual">
          <geom type="cylinder" size="0.075 0.025" zaxis="0 1 0" group="2" contype="0" conaffinity="0"
                material="tyre"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <material name="body_paint" rgba="0.85 0.45 0.1 1"/>
    <material name="tyre" rgba="0.12 0.12 0.12 1"/>
    <material name="deck" rgba="0.25 0.25 0.28 1"/>
  </asset>

  <worldbody>
    <body name="chassis" childclass="rover">
      <freejoint name="root"/>
      <!-- Mass at the axle height keeps the tipping angle on a slope at atan(0.15 / 0.075) = 63 deg;
           inertia of a uniform 0.4 x 0.2 x 0.08 m box. -->
      <inertial pos="0 0 0" mass="9.6" diaginertia="0.037 0.133 0.16"/>
      <geom name="chassis_visual" class="visual" type="box" size="0.2 0.1 0.04" pos="0 0 0.025"
            material="body_paint"/>
      <geom name="deck_visual" class="visual" type="box" size="0.12 0.08 0.015" pos="0 0 0.08" material="deck"/>
      <geom name="chassis_collision" class="collision" type="box" size="0.2 0.1 0.04" pos="0 0 0.025"/>
      <site name="imu" size="0.01" rgba="1 0 0 1" group="4"/>
      <body name="front_left_wheel" pos="0.15 0.16 0">
        <joint name="front_left_wheel" class="wheel"/>
        <inertial pos="0 0 0" mass="0.1" diaginertia="0.000225 0.000225 0.000225"/>
        <geom name="front_left_wheel" class="wheel"/>
        <geom name="front_left_wheel_visual" class="wheel_visual"/>
      </body>
      <body name="front_right_wheel" pos="0.15 -0.16 0">
        <joint name="front_right_wheel" class="wheel"/>
        <inertial pos="0 0 0" mass="0.1" diaginertia="0.000225 0.000225 0.000225"/>
        <geom name="front_right_wheel" class="wheel"/>
        <geom name="front_right_wheel_visual" class="wheel_visual"/>
      </body>
      <body name="rear_left_wheel" pos="-0.15 0.16 0">
        <joint name="rear_left_wheel" class="wheel"/>
        <inertial pos="0 0 0" mass="0.1" diaginertia="0.000225 0.000225 0.000225"/>
        <geom name="rear_left_wheel" class="wheel"/>
        <geom name="rear_left_wheel_visual" class="wheel_visual"/>
      </body>
      <body name="rear_right_wheel" pos="-0.15 -0.16 0">
        <joint name="rear_right_wheel" class="wheel"/>
        <inertial pos="0 0 0" mass="0.1" diaginertia="0.000225 0.000225 0.000225"/>
        <geom name="rear_right_wheel" class="wheel"/>
        <geom name="rear_right_wheel_visual" class="wheel_visual"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- coef 1/4: the tendon's length is the mean wheel angle, its velocity the mean wheel speed,
         and a tendon force f puts f/4 on each wheel, so the total wheel torque is f. -->
    <fixed name="throttle">
      <joint joint="front_left_wheel" coef="0.25"/>
      <joint joint="front_right_wheel" coef="0.25"/>
      <joint joint="rear_left_wheel" coef="0.25"/>
      <joint joint="rear_right_wheel" coef="0.25"/>
    </fixed>
  </tendon>

  <actuator>
    <!-- gear = total wheel torque at full throttle = 0.4 * m * g * r = 0.4 * 10 kg * 9.81 m/s^2 * 0.075 m:
         a tractive force of 0.4 of the weight (terrain.THRUST_TO_WEIGHT). -->
    <motor name="throttle" tendon="throttle" ctrlrange="-1 1" gear="2.943"/>
  </actuator>

  <sensor>
    <framepos name="chassis_pos" objtype="site" objname="imu"/>
    <framequat name="chassis_quat" objtype="site" objname="imu"/>
    <framelinvel name="chassis_linvel" objtype="site" objname="imu"/>
    <frameangvel name="chassis_angvel" objtype="site" objname="imu"/>
    <tendonvel name="wheel_speed" tendon="throttle"/>
  </sensor>
</mujoco>
