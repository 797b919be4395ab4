<!-- A cart-pole for twinplan's own-model example (docs/your_own_model.md). Sources: the
     classic cart-pole of Barto, Sutton and Anderson ("Neuronlike adaptive elements that can
     solve difficult learning control problems", IEEE SMC 13(5), 1983): a 1 kg cart, a 0.1 kg
     pole 1 m long (its centre of mass at mid-length), a 10 N force on the cart. Chosen: the
     pole a thin capsule (inertia from the geom), the rail 2 m each way (a limited slide, so
     the plan keeps within it), no friction and no collisions (contype 0). At q = 0 the pole
     points up. -->
<mujoco model="cartpole">
  <option timestep="0.005" integrator="RK4"/>
  <default>
    <geom contype="0" conaffinity="0" rgba="0.8 0.5 0.3 1"/>
  </default>
  <worldbody>
    <light pos="0 -4 4" dir="0 1 -1"/>
    <geom name="rail" type="capsule" fromto="-2 0 1 2 0 1" size="0.01" rgba="0.4 0.4 0.4 1"/>
    <body name="cart" pos="0 0 1">
      <joint name="slider" type="slide" axis="1 0 0" limited="true" range="-2 2"/>
      <geom name="cart" type="box" size="0.15 0.1 0.05" mass="1"/>
      <body name="pole">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <geom name="pole" type="capsule" fromto="0 0 0 0 0 1" size="0.02" mass="0.1"/>
        <site name="tip" pos="0 0 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="slider" gear="10" ctrlrange="-1 1"/>
  </actuator>
  <keyframe>
    <key name="hanging" qpos="0 3.141592653589793"/>
  </keyframe>
</mujoco>
