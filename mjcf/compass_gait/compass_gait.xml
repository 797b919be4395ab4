<!-- Twin of the compass_gait system: a planar biped of three point masses (hip and one per
     leg) on two straight massless legs. Every number is explained in README.md beside this
     file. The hip body does not rotate, so each leg's hinge angle is its absolute angle.
     Point masses: each inertia about its own centre is 1e-8 kg m², negligible against
     m b² = 1.25 kg m² for a leg about the hip; the geoms are massless drawings. -->
<mujoco model="compass_gait">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0001" gravity="0 0 -9.8"/>
  <default>
    <geom contype="0" conaffinity="0" mass="0"/>
    <default class="foot">
      <!-- a near-point foot: the analytic model's feet are points; a 1 mm sphere rolls 0.5 mm
           per step. Stiff, critically damped contact (2 ms, 20 timesteps) for heel strikes
           close to plastic; priority 1, so that these parameters hold against the stepping
           stones instead of a mix with theirs; μ = 1 keeps the stance foot from slipping.
           README.md gives the measurements behind each number. -->
      <geom type="sphere" size="0.001" contype="1" conaffinity="0" condim="3" priority="1"
            friction="1.0 0.005 0.0001" solref="0.002 1" solimp="0.99 0.999 0.001 0.5 2"
            rgba="0.1 0.1 0.1 1"/>
    </default>
  </default>
  <worldbody>
    <body name="hip" pos="0 0 1">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="10" diaginertia="1e-8 1e-8 1e-8"/>
      <geom name="hip" type="sphere" size="0.06" rgba="0.3 0.3 0.35 1"/>
      <body name="leg_a" pos="0 0.1 0">
        <joint name="leg_a" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 -0.5" mass="5" diaginertia="1e-8 1e-8 1e-8"/>
        <geom name="shin_a" type="capsule" fromto="0 0 0 0 0 -1" size="0.015"
              rgba="0.2 0.4 0.9 1"/>
        <geom name="foot_a" class="foot" pos="0 0 -0.999"/>
        <site name="foot_a" pos="0 0 -1"/>
      </body>
      <body name="leg_b" pos="0 -0.1 0">
        <joint name="leg_b" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 -0.5" mass="5" diaginertia="1e-8 1e-8 1e-8"/>
        <geom name="shin_b" type="capsule" fromto="0 0 0 0 0 -1" size="0.015"
              rgba="0.9 0.4 0.2 1"/>
        <geom name="foot_b" class="foot" pos="0 0 -0.999"/>
        <site name="foot_b" pos="0 0 -1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <!-- the hip torque acts between the legs: the plan's u drives the two hinges with opposite
         signs, so the non-rotating hip body takes no net torque -->
    <motor name="hip_a" joint="leg_a" ctrlrange="-20 20"/>
    <motor name="hip_b" joint="leg_b" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
