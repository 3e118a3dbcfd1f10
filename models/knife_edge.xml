<!-- A 3D knife-edge balancer (IJRR 2016 Sec. 5, line contact): the foot is an edge along the
     world x axis (hinge 'edge'); the body above it turns about its own (tilted) axis, so the
     robot is not planar, but the planar formulas hold about the edge. -->
<mujoco model="knife_edge">
  <compiler angle="radian" inertiafromgeom="false"/>
  <worldbody>
    <body name="foot">
      <joint name="edge" type="hinge" axis="1 0 0"/>
      <inertial pos="0.05 0 0.3" mass="2.0" diaginertia="0.06 0.05 0.02"/>
      <geom type="box" size="0.15 0.01 0.3" pos="0 0 0.3" contype="0" conaffinity="0"/>
      <body name="body" pos="0.1 0 0.6">
        <joint name="hip" type="hinge" axis="0.3 1 0.2"/>
        <inertial pos="0 0.05 0.35" mass="1.5" diaginertia="0.04 0.035 0.01"/>
        <geom type="capsule" fromto="0 0 0 0 0.05 0.7" size="0.02" contype="0" conaffinity="0"/>
        <body name="arm" pos="0 0.05 0.7">
          <joint name="shoulder" type="hinge" axis="0 0 1"/>
          <inertial pos="0.25 0 0" mass="0.5" diaginertia="0.001 0.01 0.01"/>
          <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.015" contype="0" conaffinity="0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
