# IJRR 2016 Sec. 3.2: a 2R balancer with G_omega = 0 everywhere.
schema: 1
model: impossible_balancer.xml
contact: {type: point, joint: q1}
actuated: [q2]
