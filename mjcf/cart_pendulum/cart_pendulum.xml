<!-- Twin of the cart_pendulum system: a differential-drive cart carrying a spherical pendulum.
     Every number is explained in README.md beside this file. -->
<mujoco model="cart_pendulum">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81" cone="elliptic"
          impratio="10"/>
  <default>
    <geom contype="0" conaffinity="0" rgba="0.7 0.7 0.75 1"/>
    <default class="tyre">
      <geom type="sphere" size="0.1" mass="0" contype="1" conaffinity="1" group="3"
            friction="1.0 0.005 0.0001" condim="3" solref="0.002 1" solimp="0.95 0.99 0.001"
            priority="1"/>
    </default>
    <default class="hub">
      <geom type="cylinder" size="0.1 0.02" euler="1.5707963267948966 0 0" mass="0.4"
            rgba="0.15 0.15 0.15 1"/>
    </default>
    <default class="suspension">
      <joint type="slide" axis="0 0 1" stiffness="4000" springref="-0.0125" damping="60"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 4" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="30 30 0.1" contype="1" conaffinity="1"
          friction="1.0 0.005 0.0001" rgba="0.85 0.85 0.8 1"/>
    <body name="chassis" pos="0 0 0.1">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <geom name="deck" type="box" size="0.2 0.15 0.03" pos="0 0 0.05" mass="3.0"/>
      <geom name="mast" type="capsule" fromto="-0.15 0 0.08 -0.15 0 0.9" size="0.015" mass="0.4"/>
      <geom name="arm" type="capsule" fromto="-0.15 0 0.9 0 0 0.9" size="0.015" mass="0.1"/>
      <body name="mount_left" pos="0 0.2 0">
        <joint name="suspension_left" class="suspension"/>
        <geom type="box" size="0.03 0.01 0.03" mass="0.1"/>
        <body name="wheel_left">
          <joint name="spin_left" type="hinge" axis="0 1 0"/>
          <geom name="hub_left" class="hub"/>
          <geom name="tyre_left" class="tyre"/>
        </body>
      </body>
      <body name="mount_right" pos="0 -0.2 0">
        <joint name="suspension_right" class="suspension"/>
        <geom type="box" size="0.03 0.01 0.03" mass="0.1"/>
        <body name="wheel_right">
          <joint name="spin_right" type="hinge" axis="0 1 0"/>
          <geom name="hub_right" class="hub"/>
          <geom name="tyre_right" class="tyre"/>
        </body>
      </body>
      <body name="pendulum" pos="0 0 0.9">
        <joint name="pivot" type="ball"/>
        <geom name="rod" type="capsule" fromto="0 0 0 0 0 -0.6" size="0.012" mass="0.3"
              rgba="0.2 0.4 0.9 1"/>
        <geom name="bob" type="sphere" pos="0 0 -0.6" size="0.04" mass="0.2" rgba="0.2 0.4 0.9 1"/>
        <site name="tip" pos="0 0 -0.6"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="drive_left" joint="spin_left" ctrlrange="-2.5 2.5"/>
    <motor name="drive_right" joint="spin_right" ctrlrange="-2.5 2.5"/>
  </actuator>
</mujoco>
