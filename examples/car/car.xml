<!-- A rear-wheel-drive car with Ackermann steering for gradflow-codegen's MuJoCo example
     (examples/car/). 3.2 kg: a 2.4 kg chassis and four 0.2 kg wheels of radius 5 cm;
     wheelbase 0.4 m (rear axle at the body origin, front axle 0.4 m ahead), track 0.3 m.
     The rear wheels are driven by velocity servos with a 0.35 N m torque limit (about the
     traction the rear tyres have: friction 1.0 on 1.6 kg); the front wheels roll freely on
     steering knuckles turned by position servos, with a steering lock of 0.6 rad.
     x is forward, y to the left, z up. -->
<mujoco model="car">
  <compiler angle="radian"/>
  <option timestep="0.001" integrator="implicitfast"/>
  <default>
    <geom friction="1.0 0.005 0.0001" solref="0.005 1"/>
    <default class="wheel">
      <geom type="cylinder" size="0.05 0.015" zaxis="0 1 0" mass="0.2" rgba="0.1 0.1 0.1 1"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="5 5 0.1" rgba="0.85 0.85 0.85 1"/>
    <body name="chassis" pos="0 0 0.05">
      <freejoint name="root"/>
      <!-- the mass centre midway between the axles: each axle carries half the weight -->
      <geom name="body" type="box" size="0.25 0.1 0.02" pos="0.2 0 0.04" mass="2.4"
            rgba="0.8 0.3 0.2 1"/>
      <site name="rear_axle" pos="0 0 0"/>
      <body name="rear_left" pos="0 0.15 0">
        <joint name="rear_left" type="hinge" axis="0 1 0" damping="0.0005"/>
        <geom class="wheel"/>
      </body>
      <body name="rear_right" pos="0 -0.15 0">
        <joint name="rear_right" type="hinge" axis="0 1 0" damping="0.0005"/>
        <geom class="wheel"/>
      </body>
      <body name="knuckle_left" pos="0.4 0.15 0">
        <joint name="steer_left" type="hinge" axis="0 0 1" range="-0.6 0.6" limited="true"
               damping="0.05" armature="0.002"/>
        <geom type="sphere" size="0.01" mass="0.01" contype="0" conaffinity="0"/>
        <body name="front_left">
          <joint name="front_left" type="hinge" axis="0 1 0" damping="0.0005"/>
          <geom class="wheel"/>
        </body>
      </body>
      <body name="knuckle_right" pos="0.4 -0.15 0">
        <joint name="steer_right" type="hinge" axis="0 0 1" range="-0.6 0.6" limited="true"
               damping="0.05" armature="0.002"/>
        <geom type="sphere" size="0.01" mass="0.01" contype="0" conaffinity="0"/>
        <body name="front_right">
          <joint name="front_right" type="hinge" axis="0 1 0" damping="0.0005"/>
          <geom class="wheel"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <velocity name="rear_left" joint="rear_left" kv="0.5" forcelimited="true"
              forcerange="-0.35 0.35"/>
    <velocity name="rear_right" joint="rear_right" kv="0.5" forcelimited="true"
              forcerange="-0.35 0.35"/>
    <position name="steer_left" joint="steer_left" kp="8" kv="0.2" forcelimited="true"
              forcerange="-2 2"/>
    <position name="steer_right" joint="steer_right" kp="8" kv="0.2" forcelimited="true"
              forcerange="-2 2"/>
  </actuator>
</mujoco>
