<!-- A differential-drive robot for gradflow-codegen's MuJoCo example (examples/diffdrive/).
     2 kg: a 1.6 kg chassis and two 0.2 kg wheels of radius 5 cm, 30 cm apart (half track
     0.15 m), each driven by a velocity servo with a 1 N m torque limit; two frictionless
     casters, 1 mm off the ground, keep it from tipping. x is forward, y to the left, z up. -->
<mujoco model="diffdrive">
  <compiler angle="radian"/>
  <option timestep="0.001" integrator="implicitfast"/>
  <default>
    <!-- Stiffer contacts than MuJoCo's default (time constant 0.02 s): the default's creep
         at the wheels left the robot wandering 3 cm and 0.1 rad around the target. -->
    <geom friction="1.0 0.005 0.0001" solref="0.005 1"/>
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="5 5 0.1" rgba="0.85 0.85 0.85 1"/>
    <body name="chassis" pos="0 0 0.05">
      <freejoint name="root"/>
      <geom name="body" type="box" size="0.15 0.1 0.025" pos="0 0 0.01" mass="1.6"
            rgba="0.2 0.4 0.8 1"/>
      <geom name="front_caster" type="sphere" size="0.019" pos="0.12 0 -0.03" mass="0.01"
            condim="1" priority="1" rgba="0.3 0.3 0.3 1"/>
      <geom name="rear_caster" type="sphere" size="0.019" pos="-0.12 0 -0.03" mass="0.01"
            condim="1" priority="1" rgba="0.3 0.3 0.3 1"/>
      <body name="left_wheel" pos="0 0.15 0">
        <joint name="left" type="hinge" axis="0 1 0" damping="0.001"/>
        <geom type="cylinder" size="0.05 0.01" zaxis="0 1 0" mass="0.2" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="right_wheel" pos="0 -0.15 0">
        <joint name="right" type="hinge" axis="0 1 0" damping="0.001"/>
        <geom type="cylinder" size="0.05 0.01" zaxis="0 1 0" mass="0.2" rgba="0.1 0.1 0.1 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <velocity name="left" joint="left" kv="2" ctrllimited="true" ctrlrange="-20 20"
              forcelimited="true" forcerange="-1 1"/>
    <velocity name="right" joint="right" kv="2" ctrllimited="true" ctrlrange="-20 20"
              forcelimited="true" forcerange="-1 1"/>
  </actuator>
</mujoco>
