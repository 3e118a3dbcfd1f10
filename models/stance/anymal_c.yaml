# ANYmal C (example-robot-data) on its right-front and left-hind feet: the virtual double
# pendulum of IJRR 2016 Sec. 7.2. Seeds: the knees bent as the robot stands (its SRDF
# 'standing' pose); raised legs (left-front, right-hind) within the URDF's joint limits.
# Hip line: through the points directly above the supporting feet when the HAA joints are
# at 0 (the HAA origins moved sideways by each leg's lateral offset, in the torso frame),
# so the robot stands with its supporting legs vertical seen from the front.
model: anymal_c
floating_base: true
contact: {type: stance, support: [RF_FOOT, LH_FOOT],
          hips: [[base, [0.2999, -0.30116, 0]], [base, [-0.2999, 0.30116, 0]]]}
stance:
  seed: {RF_HAA: 0, RF_HFE: 0.7, RF_KFE: -1,
         LH_HAA: 0, LH_HFE: -0.7, LH_KFE: 1}
  configs:
    sideways: {LF_HAA: 25deg, LF_HFE: 45deg, LF_KFE: -90deg,
               RH_HAA: -25deg, RH_HFE: -45deg, RH_KFE: 90deg}
    tucked: {LF_HAA: 0deg, LF_HFE: 80deg, LF_KFE: -160deg,
             RH_HAA: 0deg, RH_HFE: -80deg, RH_KFE: 160deg}
    down: {LF_HAA: 0deg, LF_HFE: 60deg, LF_KFE: -120deg,
           RH_HAA: 0deg, RH_HFE: -60deg, RH_KFE: 120deg}
  describe:
    sideways: legs spread sideways to the HAA outward limit (25 deg), knees bent 90 deg
    tucked: legs folded, feet under the hips (knees bent 160 deg)
    down: legs half retracted, pointing down (knees bent 120 deg, like Table 1 C)
