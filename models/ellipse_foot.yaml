# A double pendulum on an elliptical rolling foot (roll2).
schema: 1
model: ellipse_foot.xml
contact:
  type: rolling
  joints: [x, z, roll]
  foot: {body: leg, shape: ellipse, semi_axes: [0.12, 0.06], center: [0.02, 0, 0.05]}
actuated: [hip]
