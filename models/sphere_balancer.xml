<!-- A ballbot-like balancer (IJRR 2016 Sec. 6, "roll3"): a sphere of radius 0.15 m rolling on
     flat ground (three world slides and a ball joint), with a body on a universal joint
     (hinges about x then y) at the sphere's centre. The sphere frame is at its centre, so
     xi = Xi = Z = 0 and q_z = R. -->
<mujoco model="sphere_balancer">
  <compiler angle="radian" inertiafromgeom="false"/>
  <worldbody>
    <body name="ball" pos="0 0 0.15">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="roll" type="ball"/>
      <inertial pos="0 0 0" mass="3.0" diaginertia="0.027 0.027 0.027"/>
      <geom type="sphere" size="0.15" contype="0" conaffinity="0"/>
      <body name="body">
        <joint name="bx" type="hinge" axis="1 0 0"/>
        <joint name="by" type="hinge" axis="0 1 0"/>
        <inertial pos="0.01 0 0.6" mass="8.0" diaginertia="0.5 0.45 0.05"/>
        <geom type="capsule" fromto="0 0 0 0 0 1.1" size="0.05" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
