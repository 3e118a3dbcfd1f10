# IJRR 2016 Fig. 13: a gyroscopic balancer. Ordinary velocity gains are zero everywhere; the
# gyroscopic acceleration gains (Eq. 47) grow linearly with the flywheel speed.
schema: 1
model: gyro_balancer.xml
contact: {type: line, joint: edge}
actuated: [gimbal]
spinning: {spin: 40.0}
