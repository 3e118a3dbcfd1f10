<!-- A general planar double pendulum (IJRR 2016 Fig. 1 / Fig. 4) balancing on a sharp point.
     Link 1: 1.2 kg, CoM off the link axis, radius of gyration 0.12 m; link 2: 2.0 kg, CoM 0.35 m
     along it and 0.03 m aside, radius of gyration 0.10 m; joint 2 at 0.5 m.
     Plane x-z, hinge axes 0 -1 0. -->
<mujoco model="double_pendulum">
  <compiler angle="radian" inertiafromgeom="false"/>
  <worldbody>
    <body name="link1">
      <joint name="q1" type="hinge" axis="0 -1 0"/>
      <inertial pos="-0.04 0 0.22" mass="1.2" diaginertia="0.01728 0.01728 0.001"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.015" contype="0" conaffinity="0"/>
      <body name="link2" pos="0 0 0.5">
        <joint name="q2" type="hinge" axis="0 -1 0"/>
        <inertial pos="-0.03 0 0.35" mass="2.0" diaginertia="0.02 0.02 0.002"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.015" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
