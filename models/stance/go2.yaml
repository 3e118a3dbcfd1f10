# Unitree Go2 (example-robot-data) on its right-front and left-hind feet: the virtual double
# pendulum of IJRR 2016 Sec. 7.2. Seeds: the knees bent as the robot stands (its SRDF
# 'standing' pose); raised legs (left-front, right-hind) within the URDF's joint limits.
# Hip line: through the points directly above the supporting feet when the HAA joints are
# at 0 (the HAA origins moved sideways by each leg's lateral offset, in the torso frame),
# so the robot stands with its supporting legs vertical seen from the front.
model: go2
floating_base: true
contact: {type: stance, support: [FR_foot, RL_foot],
          hips: [[base, [0.1934, -0.142, 0]], [base, [-0.1934, 0.142, 0]]]}
stance:
  seed: {FR_hip_joint: 0, FR_thigh_joint: 0.8, FR_calf_joint: -1.6,
         RL_hip_joint: 0, RL_thigh_joint: 0.8, RL_calf_joint: -1.6}
  configs:
    sideways: {FL_hip_joint: 55deg, FL_thigh_joint: 27.5deg, FL_calf_joint: -55deg,
               RR_hip_joint: -55deg, RR_thigh_joint: 27.5deg, RR_calf_joint: -55deg}
    tucked: {FL_hip_joint: 0deg, FL_thigh_joint: 77deg, FL_calf_joint: -154deg,
             RR_hip_joint: 0deg, RR_thigh_joint: 77deg, RR_calf_joint: -154deg}
    down: {FL_hip_joint: 0deg, FL_thigh_joint: 60deg, FL_calf_joint: -120deg,
           RR_hip_joint: 0deg, RR_thigh_joint: 60deg, RR_calf_joint: -120deg}
  describe:
    sideways: legs extended, spread sideways (55 deg HAA, the outward limit)
    tucked: legs folded, feet under the hips (knees bent 154 deg)
    down: legs half retracted, pointing down (knees bent 120 deg, like Table 1 C)
