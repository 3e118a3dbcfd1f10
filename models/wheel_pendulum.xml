<!-- A Segway-like balancer (IJRR 2016 Sec. 6, "roll2"): a wheel of radius 0.2 m rolling on flat
     ground, modelled as two slides and a hinge, with a pendulum pivoting at the wheel centre.
     The wheel frame is at the wheel centre, so xi = Xi = Y = 0 and |X| = R. -->
<mujoco model="wheel_pendulum">
  <compiler angle="radian" inertiafromgeom="false"/>
  <worldbody>
    <body name="wheel" pos="0 0 0.2">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="roll" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 0" mass="2.0" diaginertia="0.02 0.04 0.02"/>
      <geom type="cylinder" fromto="0 -0.02 0 0 0.02 0" size="0.2" contype="0" conaffinity="0"/>
      <body name="pendulum">
        <joint name="tilt" type="hinge" axis="0 -1 0"/>
        <inertial pos="0 0 0.5" mass="5.0" diaginertia="0.3 0.3 0.02"/>
        <geom type="capsule" fromto="0 0 0 0 0 1" size="0.03" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
