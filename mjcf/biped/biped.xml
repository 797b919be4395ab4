<!-- Twin of the biped system: RAMone, a planar biped with series-elastic hips and knees
     (Smit-Anseeuw, Gleason, Zaytsev, Remy, IROS 2017), with its trunk held level (the pitch of a
     planarizing boom) so it moves on two slides. Every number is explained in README.md beside
     this file. Hinge axes point along −y, so a positive hip angle swings the leg forward (+x)
     and a negative knee angle flexes it, as in the published model. Each motor is a rotor on
     the trunk with the gearbox's reflected inertia as armature, coupled to its joint by a
     fixed tendon whose length is motor angle − joint angle: the series spring and damper. The
     rigid robot is this file edited (planner/systems/biped/model.py, `rigid_spec`): rotors and
     tendons removed, the motors on the joints, their inertia on the joints' armature. -->
<mujoco model="biped">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" gravity="0 0 -9.81"/>
  <default>
    <geom contype="0" conaffinity="0" mass="0"/>
    <joint axis="0 -1 0"/>
    <default class="foot">
      <geom type="sphere" size="0.0282" contype="1" conaffinity="0" condim="3" priority="1"
            friction="1.0 0.005 0.0001" solref="0.002 1" solimp="0.99 0.999 0.001 0.5 2"
            rgba="0.1 0.1 0.1 1"/>
    </default>
    <default class="spring_hip">
      <tendon stiffness="70" damping="7" springlength="0"/>
    </default>
    <default class="spring_knee">
      <tendon stiffness="80" damping="1" springlength="0"/>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="50 2 0.1" contype="0" conaffinity="1"
          friction="1.0 0.005 0.0001" rgba="0.85 0.85 0.8 1"/>
    <body name="trunk" pos="0 0 0.4667">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0.137675" mass="6.54" diaginertia="0.04 0.04 0.04"/>
      <geom name="trunk" type="box" pos="0 0 0.137675" size="0.06 0.1 0.1"
            rgba="0.3 0.3 0.35 1"/>
      <body name="thigh_a" pos="0 0.06 0">
        <joint name="hip_a" range="-1.5708 1.5708"/>
        <inertial pos="0 0 -0.016" mass="1.56" diaginertia="0.0085 0.0085 0.0085"/>
        <geom name="thigh_a" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02"
              rgba="0.2 0.4 0.9 1"/>
        <body name="shank_a" pos="0 0 -0.2">
          <joint name="knee_a" range="-2.3562 0"/>
          <inertial pos="0 0 -0.08" mass="0.42" diaginertia="0.0035 0.0035 0.0035"/>
          <geom name="shank_a" type="capsule" fromto="0 0 0 0 0 -0.2385" size="0.012"
                rgba="0.2 0.4 0.9 1"/>
          <geom name="foot_a" class="foot" pos="0 0 -0.2385"/>
          <site name="foot_a" pos="0 0 -0.2385"/>
        </body>
      </body>
      <body name="thigh_b" pos="0 -0.06 0">
        <joint name="hip_b" range="-1.5708 1.5708"/>
        <inertial pos="0 0 -0.016" mass="1.56" diaginertia="0.0085 0.0085 0.0085"/>
        <geom name="thigh_b" type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02"
              rgba="0.9 0.4 0.2 1"/>
        <body name="shank_b" pos="0 0 -0.2">
          <joint name="knee_b" range="-2.3562 0"/>
          <inertial pos="0 0 -0.08" mass="0.42" diaginertia="0.0035 0.0035 0.0035"/>
          <geom name="shank_b" type="capsule" fromto="0 0 0 0 0 -0.2385" size="0.012"
                rgba="0.9 0.4 0.2 1"/>
          <geom name="foot_b" class="foot" pos="0 0 -0.2385"/>
          <site name="foot_b" pos="0 0 -0.2385"/>
        </body>
      </body>
      <!-- the rotors: a rotor's own mass and inertia are in its armature; each body carries
           1 g on its hinge axis, which only adds 1 g to the trunk's translation -->
      <body name="rotor_hip_a">
        <joint name="motor_hip_a" armature="0.3025"/>
        <inertial pos="0 0 0" mass="0.001" diaginertia="1e-9 1e-9 1e-9"/>
      </body>
      <body name="rotor_knee_a">
        <joint name="motor_knee_a" armature="0.378"/>
        <inertial pos="0 0 0" mass="0.001" diaginertia="1e-9 1e-9 1e-9"/>
      </body>
      <body name="rotor_hip_b">
        <joint name="motor_hip_b" armature="0.3025"/>
        <inertial pos="0 0 0" mass="0.001" diaginertia="1e-9 1e-9 1e-9"/>
      </body>
      <body name="rotor_knee_b">
        <joint name="motor_knee_b" armature="0.378"/>
        <inertial pos="0 0 0" mass="0.001" diaginertia="1e-9 1e-9 1e-9"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="spring_hip_a" class="spring_hip">
      <joint joint="motor_hip_a" coef="1"/><joint joint="hip_a" coef="-1"/>
    </fixed>
    <fixed name="spring_knee_a" class="spring_knee">
      <joint joint="motor_knee_a" coef="1"/><joint joint="knee_a" coef="-1"/>
    </fixed>
    <fixed name="spring_hip_b" class="spring_hip">
      <joint joint="motor_hip_b" coef="1"/><joint joint="hip_b" coef="-1"/>
    </fixed>
    <fixed name="spring_knee_b" class="spring_knee">
      <joint joint="motor_knee_b" coef="1"/><joint joint="knee_b" coef="-1"/>
    </fixed>
  </tendon>
  <actuator>
    <!-- peak torque c_lim P_max / ω_max (published model): 0.0707 × 1860 W / 7.84 rad/s at the
         hips, / 7.01 rad/s at the knees -->
    <motor name="hip_a" joint="motor_hip_a" ctrlrange="-16.774 16.774"/>
    <motor name="knee_a" joint="motor_knee_a" ctrlrange="-18.759 18.759"/>
    <motor name="hip_b" joint="motor_hip_b" ctrlrange="-16.774 16.774"/>
    <motor name="knee_b" joint="motor_knee_b" ctrlrange="-18.759 18.759"/>
  </actuator>
</mujoco>
