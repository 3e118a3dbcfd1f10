# Solo12 (example-robot-data) on two diagonal feet: FL and HR on the ground, the stance legs held,
# the raised legs FR and HL balance by turning the robot about the foot line.
# level: the base is turned at every configuration so the foot line is horizontal.
schema: 1
model: solo12
floating_base: true
level: true
contact: {type: line, points: [[FL_FOOT, [0, 0, 0]], [HR_FOOT, [0, 0, 0]]]}
