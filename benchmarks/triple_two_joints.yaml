# The benchmark's map: joints 2 and 3 of the initial triple pendulum, no virtual joints.
schema: 1
model: ../models/triple_pendulum_initial.xml
contact: {type: point, joint: q1}
actuated: [q2, q3]
