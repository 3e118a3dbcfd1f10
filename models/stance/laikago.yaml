# Unitree Laikago (example-robot-data) on its right-front and left-hind feet: the virtual double
# pendulum of IJRR 2016 Sec. 7.2. Seeds: the knees bent as the robot stands (its SRDF
# 'standing' pose); raised legs (left-front, right-hind) within the URDF's joint limits.
# Hip line: through the points directly above the supporting feet when the HAA joints are
# at 0 (the HAA origins moved sideways by each leg's lateral offset, in the torso frame),
# so the robot stands with its supporting legs vertical seen from the front.
model: laikago
floating_base: true
contact: {type: stance, support: [FR_foot, RL_foot],
          hips: [[trunk, [0.21935, -0.1245, 0]], [trunk, [-0.21935, 0.1245, 0]]]}
stance:
  seed: {FR_hip_joint: 0, FR_thigh_joint: 0.7, FR_calf_joint: -1.4,
         RL_hip_joint: 0, RL_thigh_joint: 0.7, RL_calf_joint: -1.4}
  configs:
    sideways: {FL_hip_joint: 55deg, FL_thigh_joint: 20deg, FL_calf_joint: -40deg,
               RR_hip_joint: -55deg, RR_thigh_joint: 20deg, RR_calf_joint: -40deg}
    tucked: {FL_hip_joint: 0deg, FL_thigh_joint: 78.5deg, FL_calf_joint: -157deg,
             RR_hip_joint: 0deg, RR_thigh_joint: 78.5deg, RR_calf_joint: -157deg}
    down: {FL_hip_joint: 0deg, FL_thigh_joint: 60deg, FL_calf_joint: -120deg,
           RR_hip_joint: 0deg, RR_thigh_joint: 60deg, RR_calf_joint: -120deg}
  describe:
    sideways: legs extended, spread sideways (55 deg HAA, the outward limit)
    tucked: legs folded, feet under the hips (knees bent 157 deg)
    down: legs half retracted, pointing down (knees bent 120 deg, like Table 1 C)
