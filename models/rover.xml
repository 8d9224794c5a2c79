<mujoco model="rover">
  <!-- A four-wheeled rover built from primitives: a free-jointed box chassis on two solid axles of
       sphere wheels. SI units (m, kg, s, rad). One throttle drives both axles through the fixed
       tendon "throttle" (equal torque on each). The choices and the calibration of the gear are
       in models/README.md. -->
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="rover">
      <!-- The rover collides with the terrain and the trench's side walls (conaffinity 1), never
           with itself. -->
      <geom contype="1" conaffinity="0" condim="3" friction="1.5 0.005 0.0001"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" density="0"/>
      </default>
      <default class="wheel">
        <!-- Light solid wheels, 0.1 kg each: rolling inertia adds only 4 * 0.4 * 0.1 kg = 0.16 kg of
             effective mass to the 10 kg rover. -->
        <joint type="hinge" axis="0 1 0"/>
        <!-- Stiff, lightly damped tyres (priority 1: these solref values, not the terrain's, set the
             contact): with MuJoCo's default 0.02 s contacts a wheel sinks 0.4 mm into the heightfield
             and snags on every triangle edge it crosses, losing a fifth of the rover's energy per
             descent; at 3e4 / 30 it sinks 0.02 mm and loses a sixteenth. See models/README.md. -->
        <geom type="sphere" size="0.075" group="3" density="0" solref="-30000 -30" priority="1"/>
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
    <body name="chassis" pos="0 0 0.075" childclass="rover">
      <freejoint name="root"/>
      <!-- Mass at the axle height keeps the tipping angle on a slope at atan(0.15 / 0.075) = 63 deg;
           inertia of a uniform 0.4 x 0.2 x 0.08 m box. -->
      <inertial pos="0 0 0" mass="9.6" diaginertia="0.037 0.133 0.16"/>
      <geom name="chassis_visual" class="visual" type="box" size="0.2 0.1 0.04" pos="0 0 0.025"
            material="body_paint"/>
      <geom name="deck_visual" class="visual" type="box" size="0.12 0.08 0.015" pos="0 0 0.08" material="deck"/>
      <geom name="chassis_collision" class="collision" type="box" size="0.2 0.1 0.04" pos="0 0 0.025"/>
      <!-- Bumper: a sphere about the centre of mass that alone meets the pit's end wall (contype 2),
           so a hit pushes through the centre of mass and cannot pitch the rover over (the paper's
           wall just stops the car). It reaches 0.25 m, beyond the tyres at any pitch up to 45 deg. -->
      <geom name="bumper" class="collision" type="sphere" size="0.25" contype="2" rgba="0.2 0.6 1 0.2"/>
      <site name="imu" size="0.01" rgba="1 0 0 1" group="4"/>
      <!-- Solid axles: each axle's two wheels spin together on one hinge, which keeps the rover
           tracking straight (turning would have to scrub a tyre). -->
      <body name="front_axle" pos="0.15 0 0">
        <joint name="front_axle" class="wheel"/>
        <inertial pos="0 0 0" mass="0.2" diaginertia="0.0053 0.00045 0.0053"/>
        <geom name="front_left_wheel" class="wheel" pos="0 0.16 0"/>
        <geom name="front_right_wheel" class="wheel" pos="0 -0.16 0"/>
        <geom name="front_left_wheel_visual" class="wheel_visual" pos="0 0.16 0"/>
        <geom name="front_right_wheel_visual" class="wheel_visual" pos="0 -0.16 0"/>
      </body>
      <body name="rear_axle" pos="-0.15 0 0">
        <joint name="rear_axle" class="wheel"/>
        <inertial pos="0 0 0" mass="0.2" diaginertia="0.0053 0.00045 0.0053"/>
        <geom name="rear_left_wheel" class="wheel" pos="0 0.16 0"/>
        <geom name="rear_right_wheel" class="wheel" pos="0 -0.16 0"/>
        <geom name="rear_left_wheel_visual" class="wheel_visual" pos="0 0.16 0"/>
        <geom name="rear_right_wheel_visual" class="wheel_visual" pos="0 -0.16 0"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- coef 1/2: the tendon's length is the mean axle angle, its velocity the mean wheel speed,
         and a tendon force f puts f/2 on each axle, so the total wheel torque is f. -->
    <fixed name="throttle">
      <joint joint="front_axle" coef="0.5"/>
      <joint joint="rear_axle" coef="0.5"/>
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
    <!-- Onboard: what the rover itself measures (selfrescue_mj/envs/sensing.py reads these, adds
         noise, bias, encoder resolution and latency, and estimates the paper's (x, v) from them).
         An IMU at the "imu" site (chassis origin, body axes): specific force (m/s^2), angular
         velocity (rad/s) and the orientation its attitude filter reports (quaternion, world frame).
         Wheel encoders on the axles: angle (rad) and speed (rad/s) relative to the chassis. -->
    <accelerometer name="imu_accel" site="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <framequat name="imu_orientation" objtype="site" objname="imu"/>
    <jointpos name="front_axle_encoder" joint="front_axle"/>
    <jointpos name="rear_axle_encoder" joint="rear_axle"/>
    <jointvel name="front_axle_speed" joint="front_axle"/>
    <jointvel name="rear_axle_speed" joint="rear_axle"/>
  </sensor>
</mujoco>
