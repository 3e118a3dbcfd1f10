# Segway-like wheel pendulum: a circular foot rolling in the plane (IJRR Sec. 6, roll2).
schema: 1
model: wheel_pendulum.xml
contact:
  type: rolling
  joints: [x, z, roll]
  foot: {body: wheel, shape: circle, radius: 0.2}
actuated: [tilt]
