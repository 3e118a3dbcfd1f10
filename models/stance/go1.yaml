# Unitree Go1 (example-robot-data) on its right-front and left-hind feet: the virtual double
# pendulum of IJRR 2016 Sec. 7.2. Seeds: the knees bent as the robot stands (its SRDF
# 'standing' pose); raised legs (left-front, right-hind) within the URDF's joint limits.
# Hip line: through the points directly above the supporting feet when the HAA joints are
# at 0 (the HAA origins moved sideways by each leg's lateral offset, in the torso frame),
# so the robot stands with its supporting legs vertical seen from the front.
model: go1
floating_base: true
contact: {type: stance, support: [FR_foot, RL_foot],
          hips: [[base, [0.1881, -0.12675, 0]], [base, [-0.1881, 0.12675, 0]]]}
stance:
  seed: {FR_hip_joint: 0, FR_thigh_joint: 0.8, FR_calf_joint: -1.6,
         RL_hip_joint: 0, RL_thigh_joint: 0.8, RL_calf_joint: -1.6}
  configs:
    sideways: {FL_hip_joint: 45deg, FL_thigh_joint: 45deg, FL_calf_joint: -90deg,
               RR_hip_joint: -45deg, RR_thigh_joint: 45deg, RR_calf_joint: -90deg}
    tucked: {FL_hip_joint: 0deg, FL_thigh_joint: 80deg, FL_calf_joint: -160deg,
             RR_hip_joint: 0deg, RR_thigh_joint: 80deg, RR_calf_joint: -160deg}
    down: {FL_hip_joint: 0deg, FL_thigh_joint: 60deg, FL_calf_joint: -120deg,
           RR_hip_joint: 0deg, RR_thigh_joint: 60deg, RR_calf_joint: -120deg}
  describe:
    sideways: legs spread sideways to the HAA outward limit (45 deg), knees bent 90 deg
    tucked: legs folded, feet under the hips (knees bent 160 deg)
    down: legs half retracted, pointing down (knees bent 120 deg, like Table 1 C)
