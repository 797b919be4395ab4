<!-- A two-link arm in the vertical plane for twinplan's own-model example
     (docs/your_own_model.md): a shoulder and an elbow hinge on a fixed base, each link 0.5 m
     and 1 kg (thin capsules, inertia from the geoms), a hand site at the forearm's end. All
     numbers chosen for the example: 20 N m motors (gear 20, ctrl in [-1, 1]), enough to hold
     the outstretched arm (9.81 · (0.25 + 0.75) ≈ 9.8 N m at the shoulder) and move
     it within a second; joint damping 0.1 N m s/rad; the elbow limited to [-2.6, 2.6] rad;
     no collisions. At q = 0 the arm points along +x. -->
<mujoco model="arm">
  <compiler angle="radian"/>  <!-- MuJoCo reads angles in degrees unless told -->
  <option timestep="0.002" integrator="RK4"/>
  <default>
    <joint type="hinge" axis="0 -1 0" damping="0.1"/>
    <geom type="capsule" size="0.03" mass="1" contype="0" conaffinity="0" rgba="0.5 0.7 0.4 1"/>
  </default>
  <worldbody>
    <light pos="0 -3 3" dir="0 1 -1"/>
    <geom name="base" type="cylinder" fromto="0 -0.05 1 0 0.05 1" size="0.06" mass="0"/>
    <body name="upper" pos="0 0 1">
      <joint name="shoulder"/>
      <geom name="upper" fromto="0 0 0 0.5 0 0"/>
      <body name="fore" pos="0.5 0 0">
        <joint name="elbow" limited="true" range="-2.6 2.6"/>
        <geom name="fore" fromto="0 0 0 0.5 0 0"/>
        <site name="hand" pos="0.5 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder" joint="shoulder" gear="20" ctrlrange="-1 1"/>
    <motor name="elbow" joint="elbow" gear="20" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
