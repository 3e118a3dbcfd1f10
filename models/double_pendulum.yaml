# A general planar double pendulum on a sharp point.
schema: 1
model: double_pendulum.xml
contact: {type: point, joint: q1}
actuated: [q2]
parameters:
  link1_length: {body: link2, field: pos, index: 2}
  mass2: {body: link2, field: mass}
