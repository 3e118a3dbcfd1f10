# Spatial double pendulum on a ball joint: 3D gains (Eq. 32) and G_min (Fig. 6).
schema: 1
model: spatial_double_pendulum.xml
contact: {type: point, joint: contact}
actuated: [hx, hy]
virtual_joints:
  diagonal: {hx: 0.7071067811865476, hy: 0.7071067811865476}
metric: {norm: inf}
