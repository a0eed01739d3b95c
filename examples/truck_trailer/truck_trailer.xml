<!-- A 1:10 RC truck pulling a passive trailer, for gradflow-codegen's MuJoCo example
     (examples/truck_trailer/). The truck: a 1.6 kg chassis and four 0.1 kg wheels of radius
     4 cm; wheelbase 0.3 m (rear axle at the body origin, front axle 0.3 m ahead), track
     0.24 m; rear wheels on velocity servos with a 0.25 N m torque limit (about the rear tyres' traction), front wheels rolling
     freely on steering knuckles turned by position servos (steering lock 0.6 rad). The
     trailer: a 0.5 kg frame on the truck's rear axle (the hitch: free yaw and pitch), its
     two free wheels on an axle 0.45 m behind it, track 0.2 m. Friction contacts everywhere.
     x is forward, y to the left, z up. -->
<mujoco model="truck_trailer">
  <compiler angle="radian"/>
  <option timestep="0.001" integrator="implicitfast"/>
  <default>
    <geom friction="1.0 0.005 0.0001" solref="0.005 1"/>
    <default class="wheel">
      <geom type="cylinder" size="0.04 0.012" zaxis="0 1 0" mass="0.1" rgba="0.1 0.1 0.1 1"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="5 5 0.1" rgba="0.85 0.85 0.85 1"/>
    <body name="chassis" pos="0 0 0.04">
      <freejoint name="root"/>
      <!-- the mass centre a third of the wheelbase ahead of the rear axle (the battery sits
           over the driven wheels) -->
      <geom name="body" type="box" size="0.19 0.08 0.02" pos="0.1 0 0.04" mass="1.6"
            rgba="0.2 0.4 0.8 1"/>
      <site name="rear_axle" pos="0 0 0"/>
      <body name="rear_left" pos="0 0.12 0">
        <joint name="rear_left" type="hinge" axis="0 1 0" damping="0.0003"/>
        <geom class="wheel"/>
      </body>
      <body name="rear_right" pos="0 -0.12 0">
        <joint name="rear_right" type="hinge" axis="0 1 0" damping="0.0003"/>
        <geom class="wheel"/>
      </body>
      <body name="knuckle_left" pos="0.3 0.12 0">
        <joint name="steer_left" type="hinge" axis="0 0 1" range="-0.6 0.6" limited="true"
               damping="0.03" armature="0.001"/>
        <geom type="sphere" size="0.008" mass="0.01" contype="0" conaffinity="0"/>
        <body name="front_left">
          <joint name="front_left" type="hinge" axis="0 1 0" damping="0.0003"/>
          <geom class="wheel"/>
        </body>
      </body>
      <body name="knuckle_right" pos="0.3 -0.12 0">
        <joint name="steer_right" type="hinge" axis="0 0 1" range="-0.6 0.6" limited="true"
               damping="0.03" armature="0.001"/>
        <geom type="sphere" size="0.008" mass="0.01" contype="0" conaffinity="0"/>
        <body name="front_right">
          <joint name="front_right" type="hinge" axis="0 1 0" damping="0.0003"/>
          <geom class="wheel"/>
        </body>
      </body>
      <!-- the trailer, hitched at the rear axle: it yaws on the hitch and pitches freely
           about it, so that it rests on its own wheels and the hitch (six rigidly held
           wheels would lift some off the ground) -->
      <body name="trailer" pos="0 0 0">
        <joint name="hitch" type="hinge" axis="0 0 1" damping="0.001"/>
        <joint name="hitch_pitch" type="hinge" axis="0 1 0" damping="0.001"/>
        <geom name="drawbar" type="capsule" fromto="-0.02 0 0.05 -0.3 0 0.05" size="0.008"
              mass="0.05" contype="0" conaffinity="0" rgba="0.3 0.3 0.3 1"/>
        <geom name="bed" type="box" size="0.12 0.09 0.015" pos="-0.45 0 0.06" mass="0.45"
              contype="0" conaffinity="0" rgba="0.9 0.7 0.2 1"/>
        <site name="trailer_axle" pos="-0.45 0 0"/>
        <body name="trailer_left" pos="-0.45 0.1 0">
          <joint name="trailer_left" type="hinge" axis="0 1 0" damping="0.0003"/>
          <geom class="wheel"/>
        </body>
        <body name="trailer_right" pos="-0.45 -0.1 0">
          <joint name="trailer_right" type="hinge" axis="0 1 0" damping="0.0003"/>
          <geom class="wheel"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <velocity name="rear_left" joint="rear_left" kv="0.5" forcelimited="true"
              forcerange="-0.25 0.25"/>
    <velocity name="rear_right" joint="rear_right" kv="0.5" forcelimited="true"
              forcerange="-0.25 0.25"/>
    <position name="steer_left" joint="steer_left" kp="4" kv="0.1" forcelimited="true"
              forcerange="-1 1"/>
    <position name="steer_right" joint="steer_right" kp="4" kv="0.1" forcelimited="true"
              forcerange="-1 1"/>
  </actuator>
</mujoco>
