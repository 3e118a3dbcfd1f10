# Solo12 (example-robot-data) on its right-front and left-hind feet: the virtual double
# pendulum of IJRR 2016 Sec. 7.2. Seeds: the knees bent as the robot stands (its SRDF
# 'standing' pose); raised legs (left-front, right-hind) within the URDF's joint limits.
# Hip line: through the points directly above the supporting feet when the HAA joints are
# at 0 (the HAA origins moved sideways by each leg's lateral offset, in the torso frame),
# so the robot stands with its supporting legs vertical seen from the front.
model: solo12
floating_base: true
contact: {type: stance, support: [FR_FOOT, HL_FOOT],
          hips: [[base_link, [0.1946, -0.14695, 0]], [base_link, [-0.1946, 0.14695, 0]]]}
stance:
  seed: {FR_HAA: 0, FR_HFE: 0.8, FR_KFE: -1.6,
         HL_HAA: 0, HL_HFE: -0.8, HL_KFE: 1.6}
  configs:
    sideways: {FL_HAA: 90deg, FL_HFE: 10deg, FL_KFE: -20deg,
               HR_HAA: -90deg, HR_HFE: -10deg, HR_KFE: 20deg}
    tucked: {FL_HAA: 0deg, FL_HFE: 80deg, FL_KFE: -160deg,
             HR_HAA: 0deg, HR_HFE: -80deg, HR_KFE: 160deg}
    down: {FL_HAA: 0deg, FL_HFE: 60deg, FL_KFE: -120deg,
           HR_HAA: 0deg, HR_HFE: -60deg, HR_KFE: 120deg}
  describe:
    sideways: legs extended, spread sideways (90 deg HAA)
    tucked: legs folded, feet under the hips (knees bent 160 deg)
    down: legs half retracted, pointing down (knees bent 120 deg, like Table 1 C)
