<!-- An acrobot for twinplan's own-model example (docs/your_own_model.md): two 1 m links of
     1 kg hanging from a passive shoulder, a motor at the elbow.
     Sources: link lengths and masses are Spong's acrobot (M. W. Spong, "The swing up control
     problem for the Acrobot", IEEE Control Systems 15(1), 1995: m = 1 kg, l = 1 m, the centre
     of mass at mid-link), the links thin rods (capsule geoms of 2.5 cm radius, inertia from the
     geoms). Chosen: a 10 N m elbow motor (gear 10, ctrl in [-1, 1]), so the swing-up takes
     a few seconds; joint damping 0.05 N m s/rad, dm_control's acrobot value; no floor and no
     collisions (contype 0): the task is contact-free. At q = 0 both links point up. -->
<mujoco model="acrobot">
  <option timestep="0.005" integrator="RK4"/>
  <default>
    <joint type="hinge" axis="0 1 0" damping="0.05"/>
    <geom type="capsule" size="0.025" mass="1" contype="0" conaffinity="0" rgba="0.3 0.5 0.8 1"/>
  </default>
  <worldbody>
    <light pos="0 -3 4" dir="0 1 -1"/>
    <body name="upper_arm" pos="0 0 2.2">
      <joint name="shoulder"/>
      <geom name="upper_arm" fromto="0 0 0 0 0 1"/>
      <body name="lower_arm" pos="0 0 1">
        <joint name="elbow"/>
        <geom name="lower_arm" fromto="0 0 0 0 0 1"/>
        <site name="tip" pos="0 0 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="elbow" joint="elbow" gear="10" ctrlrange="-1 1"/>
  </actuator>
  <keyframe>
    <key name="hanging" qpos="3.141592653589793 0"/>
    <key name="upright" qpos="0 0"/>
  </keyframe>
</mujoco>
