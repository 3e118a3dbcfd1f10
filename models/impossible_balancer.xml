<!-- The impossible balancer of IJRR 2016 Sec. 3.2 (Fig. 5): G_omega = 0 for every q2.
     m1 = m2 = 1 kg, l = c2 = 1 m, link 1's CoM at the foot, r1 = r2 = 0.3 m (I = m r^2 = 0.09).
     Plane x-z, hinge axes 0 -1 0. At q2 = pi the CoM reaches the foot and G_omega is undefined. -->
<mujoco model="impossible_balancer">
  <compiler angle="radian" inertiafromgeom="false"/>
  <worldbody>
    <body name="link1">
      <joint name="q1" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.09 0.09 0.09"/>
      <geom type="capsule" fromto="0 0 0 0 0 1" size="0.02" contype="0" conaffinity="0"/>
      <body name="link2" pos="0 0 1">
        <joint name="q2" type="hinge" axis="0 -1 0"/>
        <inertial pos="0 0 1" mass="1" diaginertia="0.09 0.09 0.09"/>
        <geom type="capsule" fromto="0 0 0 0 0 1" size="0.02" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
