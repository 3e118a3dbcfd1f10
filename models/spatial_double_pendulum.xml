<!-- A spatial double pendulum (IJRR 2016 Sec. 5) on a sharp point: link 1 on a ball joint at the
     foot, link 2 on a universal joint (hinges about x then y) at the top of link 1.
     Link 1: 1.0 kg, CoM 0.45 m up and slightly off-axis; link 2: 0.8 kg, CoM 0.4 m along it. -->
<mujoco model="spatial_double_pendulum">
  <compiler angle="radian" inertiafromgeom="false"/>
  <worldbody>
    <body name="link1">
      <joint name="contact" type="ball"/>
      <inertial pos="0.02 -0.01 0.45" mass="1.0" diaginertia="0.028 0.026 0.004"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.9" size="0.02" contype="0" conaffinity="0"/>
      <body name="link2" pos="0 0 0.9">
        <joint name="hx" type="hinge" axis="1 0 0"/>
        <joint name="hy" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0.01 0.4" mass="0.8" quat="0.9962 0 0.0872 0" diaginertia="0.017 0.015 0.003"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.8" size="0.02" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
