<!--
  e-puck-like differential-drive robot (real geometry: body 70 mm across, 50 mm tall,
  wheel radius 20.5 mm, wheel separation 53 mm, about 150 g).

  Body frame: origin on the wheel axle midpoint, x forward, y left, z up; at rest the origin is
  20.5 mm above the floor.  Contacts are kept cheap on purpose: each wheel collides with the
  floor through one sphere (one contact point; the visual cylinder does not collide) and carries
  the whole weight; two frictionless sliders 1 mm above the floor (condim 1, priority 1 so the
  contact keeps condim 1 and does not brake the wheels) only touch when the robot pitches.  The chassis cylinder only collides with walls, pillars and
  other robots, never with the floor.

  Wheel joints carry 5e-5 kg m^2 of armature (the reflected inertia of the geared stepper):
  without it the velocity servo is far stiffer than the wheel and the tyres creep under the
  soft contact, which showed up as ~18 deg of odometry heading error in 10 s. The tyre contact
  is stiffer than MuJoCo's default (solref 0.004 s, clamped by MuJoCo to 2 physics steps).

  Geom groups: 2 chassis (seen by ray-cast sensors), 3 wheels and sliders (never ray-cast,
  hidden by MuJoCo's renderers by default), 0 visual only (never ray-cast, shown by default):
  the orange top plate, the dark nose stripe from the centre to the front edge (the heading)
  and the wheels.  Sites (the sensor origin) are in group 4, hidden.  contype/conaffinity
  bits: 1 floor, 2 wheels/sliders, 4 static obstacles, 8 e-puck chassis, 16 quadrotor hulls.
-->
<mujoco model="epuck">
  <worldbody>
    <body name="epuck">
      <!-- Batteries sit low: the centre of mass is 4 mm below the axle, so the robot hangs
           stably on its wheels and the sliders (1 mm clear of the floor) only catch pitching. -->
      <inertial pos="0 0 -0.004" mass="0.130" diaginertia="6.7e-5 6.7e-5 8.0e-5"/>
      <geom name="chassis" type="cylinder" size="0.035 0.025" pos="0 0 0.0075" mass="0"
            group="2" contype="8" conaffinity="28" friction="0.3 0.005 0.0001"
            rgba="0.85 0.85 0.80 1"/>
      <geom name="top_plate" type="cylinder" size="0.034 0.001" pos="0 0 0.0335"
            contype="0" conaffinity="0" group="0" mass="0" rgba="0.90 0.47 0.16 1"/>
      <geom name="front_marker" type="box" size="0.016 0.005 0.0008" pos="0.017 0 0.0350"
            contype="0" conaffinity="0" group="0" mass="0" rgba="0.12 0.1 0.1 1"/>
      <site name="eye" pos="0 0 0.0075" size="0.004" group="4"/>
      <body name="left_wheel" pos="0 0.0265 0">
        <joint name="left" type="hinge" axis="0 1 0" damping="1e-6" armature="5e-5"/>
        <geom name="left_tyre" type="sphere" size="0.0205" mass="0.008" group="3"
              contype="2" conaffinity="1" condim="3" friction="1.0 0.005 0.0001"
              priority="1" solref="0.004 1" solimp="0.99 0.999 0.001"
              rgba="0 0 0 0"/>
        <geom name="left_wheel_visual" type="cylinder" size="0.0205 0.0015" zaxis="0 1 0"
              contype="0" conaffinity="0" mass="0" group="0" rgba="0.15 0.15 0.15 1"/>
      </body>
      <body name="right_wheel" pos="0 -0.0265 0">
        <joint name="right" type="hinge" axis="0 1 0" damping="1e-6" armature="5e-5"/>
        <geom name="right_tyre" type="sphere" size="0.0205" mass="0.008" group="3"
              contype="2" conaffinity="1" condim="3" friction="1.0 0.005 0.0001"
              priority="1" solref="0.004 1" solimp="0.99 0.999 0.001"
              rgba="0 0 0 0"/>
        <geom name="right_wheel_visual" type="cylinder" size="0.0205 0.0015" zaxis="0 1 0"
              contype="0" conaffinity="0" mass="0" group="0" rgba="0.15 0.15 0.15 1"/>
      </body>
      <geom name="front_slider" type="sphere" size="0.004" pos="0.025 0 -0.0155" mass="0.001"
            group="3" contype="2" conaffinity="1" condim="1" priority="1" rgba="0.3 0.3 0.3 1"/>
      <geom name="rear_slider" type="sphere" size="0.004" pos="-0.025 0 -0.0155" mass="0.001"
            group="3" contype="2" conaffinity="1" condim="1" priority="1" rgba="0.3 0.3 0.3 1"/>
    </body>
  </worldbody>
  <actuator>
    <!-- Wheel speed servos; ctrlrange = the e-puck's 1000 steps/s = 2*pi rad/s. -->
    <velocity name="left_motor" joint="left" kv="0.004" ctrlrange="-6.2832 6.2832"
              forcerange="-0.005 0.005"/>
    <velocity name="right_motor" joint="right" kv="0.004" ctrlrange="-6.2832 6.2832"
              forcerange="-0.005 0.005"/>
  </actuator>
</mujoco>
