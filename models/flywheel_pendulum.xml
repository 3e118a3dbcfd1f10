<!-- A reaction-wheel (flywheel) pendulum, IJRR 2016 Eq. 16: link 2 is a flywheel whose CoM is on
     joint 2's axis (c2 = 0), so G_omega = -H12/H11 is a constant: the flywheel's inertia over the
     whole robot's inertia about the foot.
     Pendulum: 1.5 kg at 0.35 m, I = 0.02 kg m^2; flywheel at 0.5 m: 0.6 kg, radius 0.12 m disc
     (I_axis = m r^2 / 2 = 0.00432). Plane x-z, hinge axes 0 -1 0. -->
<mujoco model="flywheel_pendulum">
  <compiler angle="radian" inertiafromgeom="false"/>
  <worldbody>
    <body name="pendulum">
      <joint name="q1" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 0.35" mass="1.5" diaginertia="0.02 0.02 0.002"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.015" contype="0" conaffinity="0"/>
      <body name="flywheel" pos="0 0 0.5">
        <joint name="wheel" type="hinge" axis="0 -1 0"/>
        <inertial pos="0 0 0" mass="0.6" diaginertia="0.00216 0.00432 0.00216"/>
        <geom type="cylinder" fromto="0 -0.01 0 0 0.01 0" size="0.12" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
