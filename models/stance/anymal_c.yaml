# ANYmal C (example-robot-data) on its right-front and left-hind feet: the virtual double
# pendulum of IJRR 2016 Sec. 7.2. Seeds: the knees bent as the robot stands (its SRDF
# 'standing' pose); raised legs (left-front, right-hind) within the URDF's joint limits.
model: anymal_c
floating_base: true
contact: {type: stance, support: [RF_FOOT, LH_FOOT]}
stance:
  seed: {RF_HAA: 0, RF_HFE: 0.7, RF_KFE: -1,
         LH_HAA: 0, LH_HFE: -0.7, LH_KFE: 1}
  configs:
    sideways: {LF_HAA: 25deg, LF_HFE: 45deg, LF_KFE: -90deg,
               RH_HAA: -25deg, RH_HFE: -45deg, RH_KFE: 90deg}
    tucked: {LF_HAA: 0deg, LF_HFE: 75deg, LF_KFE: -150deg,
             RH_HAA: 0deg, RH_HFE: -75deg, RH_KFE: 150deg}
    down: {LF_HAA: 0deg, LF_HFE: 60deg, LF_KFE: -120deg,
           RH_HAA: 0deg, RH_HFE: -60deg, RH_KFE: 120deg}
  describe:
    sideways: legs spread sideways to the HAA outward limit (25 deg), knees bent 90 deg
    tucked: legs folded, feet under the hips (knees bent 150 deg)
    down: legs half retracted, pointing down (knees bent 120 deg, like Table 1 C)
