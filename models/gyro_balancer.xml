<!-- The gyroscopic-force balancer of IJRR 2016 Fig. 13 (Sec. 8): a foot on a knife edge along
     world x, a middle body (gimbal) turned by an actuated joint whose axis (vertical) is at right
     angles to the line of contact, and a flywheel spinning about the gimbal's y axis.
     Gimbal and flywheel have their CoM on the gimbal axis, so inertial balancing is impossible
     (G_omega = 0 everywhere); a spinning flywheel balances by gyroscopic forces instead. -->
<mujoco model="gyro_balancer">
  <compiler angle="radian" inertiafromgeom="false"/>
  <worldbody>
    <body name="foot">
      <joint name="edge" type="hinge" axis="1 0 0"/>
      <inertial pos="0 0 0.15" mass="1.0" diaginertia="0.01 0.01 0.004"/>
      <geom type="box" size="0.1 0.02 0.15" pos="0 0 0.15" contype="0" conaffinity="0"/>
      <body name="gimbal" pos="0 0 0.5">
        <joint name="gimbal" type="hinge" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.004 0.003 0.002"/>
        <geom type="box" size="0.14 0.03 0.03" contype="0" conaffinity="0"/>
        <body name="flywheel">
          <joint name="spin" type="hinge" axis="0 1 0"/>
          <inertial pos="0 0 0" mass="1.0" diaginertia="0.01 0.02 0.01"/>
          <geom type="cylinder" fromto="0 -0.01 0 0 0.01 0" size="0.2" contype="0" conaffinity="0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
