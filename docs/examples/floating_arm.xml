<!-- A free-floating base carrying an arm, in free fall, for twinplan's own-model example
     (docs/your_own_model.md): the base on a free joint, a passive link on a ball joint
     under it, and a two-link arm on motor-driven hinges — it exercises a free joint's and a
     ball joint's quaternions end to end. All numbers chosen for the example: a 4 kg box base
     (0.3 × 0.3 × 0.2 m), 0.5 kg links of 0.4 m, 2 N m motors, hinge damping 0.02 N m s/rad. The
     ball joint is undamped: the thin tail's inertia about its own axis is 1e-4 kg m², so any
     damping there is a stiff mode (0.02 N m s/rad decays in 5 ms, and the plan's RK4 steps of
     25 ms amplified it: the plan spun the tail at 117 rad/s in its last interval, measured).
     No floor and no collisions: the plan and the twin fall together. -->
<mujoco model="floating_arm">
  <option timestep="0.002" integrator="RK4"/>
  <default>
    <geom contype="0" conaffinity="0" rgba="0.7 0.6 0.4 1"/>
    <joint type="hinge" damping="0.02"/>
  </default>
  <worldbody>
    <light pos="0 -3 4" dir="0 1 -1"/>
    <body name="base" pos="0 0 3">
      <freejoint name="base"/>
      <geom name="base" type="box" size="0.15 0.15 0.1" mass="4"/>
      <body name="tail" pos="0 0 -0.1">
        <joint name="tail" type="ball" damping="0"/>
        <geom name="tail" type="capsule" fromto="0 0 0 0 0 -0.4" size="0.02" mass="0.5"/>
      </body>
      <body name="upper" pos="0.15 0 0.1">
        <joint name="shoulder" type="hinge" axis="0 1 0"/>
        <geom name="upper" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02" mass="0.5"/>
        <body name="fore" pos="0.4 0 0">
          <joint name="elbow" type="hinge" axis="0 1 0"/>
          <geom name="fore" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02" mass="0.5"/>
          <site name="hand" pos="0.4 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder" joint="shoulder" gear="2" ctrlrange="-1 1"/>
    <motor name="elbow" joint="elbow" gear="2" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
