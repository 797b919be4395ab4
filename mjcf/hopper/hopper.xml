<!-- Twin of the hopper system: the planar one-legged hopper of the contact-implicit literature
     (body position x, z; leg angle theta; leg length r). Every number is explained in
     README.md beside this file. The body and its leg housing turn together on theta; the foot,
     the leg's mass, slides along the leg on r. -->
<mujoco model="hopper">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0002" gravity="0 0 -9.81"/>
  <default>
    <geom contype="0" conaffinity="0" mass="0"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="20 2 0.1" contype="0" conaffinity="1"
          rgba="0.85 0.85 0.8 1"/>
    <body name="body">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="theta" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.25 0.25 0.25"/>
      <geom name="body" type="sphere" size="0.06" rgba="0.3 0.3 0.35 1"/>
      <body name="housing">
        <!-- the leg's turning inertia, welded to the body: both turn on theta -->
        <inertial pos="0 0 0" mass="0" diaginertia="0.025 0.025 0.025"/>
        <geom name="housing" type="capsule" fromto="0 0 0 0 0 -0.1" size="0.02"
              rgba="0.2 0.4 0.9 1"/>
        <body name="foot">
          <joint name="r" type="slide" axis="0 0 -1" range="0.1 0.5"/>
          <inertial pos="0 0 0" mass="0.1" diaginertia="1e-6 1e-6 1e-6"/>
          <geom name="shank" type="capsule" fromto="0 0 0 0 0 0.1" size="0.012"
                rgba="0.9 0.4 0.2 1"/>
          <geom name="foot" type="sphere" size="0.02" contype="1" conaffinity="0" condim="3"
                priority="1"
                friction="0.45 0.005 0.0001" solref="0.001 1" solimp="0.99 0.999 0.001 0.5 2"
                rgba="0.1 0.1 0.1 1"/>
          <site name="foot" pos="0 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="torque" joint="theta" ctrlrange="-50 50"/>
    <motor name="thrust" joint="r" ctrlrange="-50 50"/>
  </actuator>
  <keyframe>
    <!-- standing at rest: hip 0.5 m up, leg vertical, foot on the floor -->
    <key name="stand" qpos="0 0.5 0 0.48"/>
  </keyframe>
</mujoco>
