<!--
  Crazyflie-2.x-like quadrotor: 27 g, diagonal inertia (1.4e-5, 1.4e-5, 2.2e-5) kg m^2,
  motors on a 92 mm diagonal (x configuration), thrust limit from the real thrust-to-weight
  ratio of about 2.25 (0.596 N in all, 0.149 N per motor).  Each motor is one actuator on its
  site producing thrust along body z and a reaction yaw moment km/kf = 7.94e-12 / 3.16e-10
  = 0.025127 m per newton of thrust, with the sign of the rotor's spin.

  Body frame: origin at the centre of mass, x forward (between motors 1 and 4), y left, z up.
  Motor numbering counter-clockwise from front-right: m1 (+x,-y), m2 (-x,-y), m3 (-x,+y),
  m4 (+x,+y); m1 and m3 spin clockwise seen from above (reaction moment +z), m2 and m4
  counter-clockwise (reaction -z).

  Geom groups: 2 hull (collides; seen by ray-cast sensors; drawn faint: a fully transparent
  geom would be skipped by MuJoCo's ray casts), 0 visual only (never ray-cast, shown by MuJoCo's
  renderers by default): arms, the blue board with a dark nose stripe towards +x (the heading),
  and the rotors, the front pair (m1, m4) red and the rear pair grey.  Sites (sensor origin,
  motors) are in group 4, hidden.
-->
<mujoco model="quadrotor">
  <worldbody>
    <body name="quadrotor">
      <inertial pos="0 0 0" mass="0.027" diaginertia="1.4e-5 1.4e-5 2.2e-5"/>
      <geom name="hull" type="box" size="0.046 0.046 0.012" mass="0" group="2" contype="16"
            conaffinity="29" friction="0.5 0.005 0.0001" rgba="0.2 0.4 0.9 0.12"/>
      <geom name="arm_a" type="box" size="0.046 0.003 0.002" euler="0 0 45" mass="0"
            contype="0" conaffinity="0" group="0" rgba="0.1 0.1 0.1 1"/>
      <geom name="arm_b" type="box" size="0.046 0.003 0.002" euler="0 0 -45" mass="0"
            contype="0" conaffinity="0" group="0" rgba="0.1 0.1 0.1 1"/>
      <geom name="pcb" type="box" size="0.015 0.015 0.004" mass="0" contype="0"
            conaffinity="0" group="0" rgba="0.16 0.47 0.90 1"/>
      <geom name="front_marker" type="box" size="0.009 0.004 0.0008" pos="0.006 0 0.0045"
            mass="0" contype="0" conaffinity="0" group="0" rgba="0.12 0.1 0.1 1"/>
      <geom name="prop1" type="cylinder" size="0.023 0.001" pos="0.0325 -0.0325 0.006"
            mass="0" contype="0" conaffinity="0" group="0" rgba="0.9 0.2 0.1 0.8"/>
      <geom name="prop2" type="cylinder" size="0.023 0.001" pos="-0.0325 -0.0325 0.006"
            mass="0" contype="0" conaffinity="0" group="0" rgba="0.75 0.75 0.75 0.8"/>
      <geom name="prop3" type="cylinder" size="0.023 0.001" pos="-0.0325 0.0325 0.006"
            mass="0" contype="0" conaffinity="0" group="0" rgba="0.75 0.75 0.75 0.8"/>
      <geom name="prop4" type="cylinder" size="0.023 0.001" pos="0.0325 0.0325 0.006"
            mass="0" contype="0" conaffinity="0" group="0" rgba="0.9 0.2 0.1 0.8"/>
      <site name="eye" pos="0 0 0" size="0.004" group="4"/>
      <site name="m1" pos="0.0325 -0.0325 0" size="0.003" group="4"/>
      <site name="m2" pos="-0.0325 -0.0325 0" size="0.003" group="4"/>
      <site name="m3" pos="-0.0325 0.0325 0" size="0.003" group="4"/>
      <site name="m4" pos="0.0325 0.0325 0" size="0.003" group="4"/>
    </body>
  </worldbody>
  <actuator>
    <general name="thrust1" site="m1" gear="0 0 1 0 0 0.025127" ctrllimited="true" ctrlrange="0 0.149"/>
    <general name="thrust2" site="m2" gear="0 0 1 0 0 -0.025127" ctrllimited="true" ctrlrange="0 0.149"/>
    <general name="thrust3" site="m3" gear="0 0 1 0 0 0.025127" ctrllimited="true" ctrlrange="0 0.149"/>
    <general name="thrust4" site="m4" gear="0 0 1 0 0 -0.025127" ctrllimited="true" ctrlrange="0 0.149"/>
  </actuator>
</mujoco>
