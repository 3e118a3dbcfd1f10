<!-- A double pendulum on an elliptical rolling foot (IJRR Sec. 6, roll2): the ellipse (semi-axes
     0.12 m along the leg's x, 0.06 m along its z) is centred 0.05 m above the leg frame's
     origin and 0.02 m forward, so the contact is not at a vertex in general. -->
<mujoco model="ellipse_foot">
  <compiler angle="radian" inertiafromgeom="false"/>
  <worldbody>
    <body name="leg" pos="0 0 0.1">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="roll" type="hinge" axis="0 -1 0"/>
      <inertial pos="0.01 0 0.3" mass="1.5" diaginertia="0.03 0.03 0.003"/>
      <geom type="ellipsoid" size="0.12 0.02 0.06" pos="0.02 0 0.05" contype="0" conaffinity="0"/>
      <body name="upper" pos="0 0 0.6">
        <joint name="hip" type="hinge" axis="0 -1 0"/>
        <inertial pos="0 0 0.35" mass="2.0" diaginertia="0.04 0.04 0.004"/>
      </body>
    </body>
  </worldbody>
</mujoco>
