# Reaction-wheel pendulum (IJRR 2016 Eq. 16): G_omega constant.
schema: 1
model: flywheel_pendulum.xml
contact: {type: point, joint: q1}
actuated: [wheel]
