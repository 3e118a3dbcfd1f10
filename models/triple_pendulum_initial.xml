<!-- Triple pendulum, initial design
     Planar triple pendulum of IJRR 2016 Sec. 7.1 balancing on a sharp point (joint q1).
     Links 0.3/0.3/0.3 m, point masses 0.5/0.5/0.5 kg at the far end of each link.
     Plane x-z, hinge axes 0 -1 0 (angles counter-clockwise with x right, z up); q = 0 is straight up.
     MuJoCo needs a positive inertia on moving bodies: 1e-12 kg m^2 stands in for the point masses. -->
<mujoco model="triple_pendulum_initial">
  <compiler angle="radian" inertiafromgeom="false"/>
  <worldbody>
    <body name="link1">
      <joint name="q1" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 0.3" mass="0.5" diaginertia="1e-12 1e-12 1e-12"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.01" contype="0" conaffinity="0"/>
      <body name="link2" pos="0 0 0.3">
        <joint name="q2" type="hinge" axis="0 -1 0"/>
        <inertial pos="0 0 0.3" mass="0.5" diaginertia="1e-12 1e-12 1e-12"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.01" contype="0" conaffinity="0"/>
        <body name="link3" pos="0 0 0.3">
          <joint name="q3" type="hinge" axis="0 -1 0"/>
          <inertial pos="0 0 0.3" mass="0.5" diaginertia="1e-12 1e-12 1e-12"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.01" contype="0" conaffinity="0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
