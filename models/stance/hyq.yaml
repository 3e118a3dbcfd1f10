# HyQ on its right-front and left-hind feet, IJRR 2016 Sec. 7.2 and Table 1.
model: hyq
floating_base: true
contact: {type: stance, support: [rf_foot, lh_foot]}
stance:
  seed: {rf_hfe_joint: 0.5, rf_kfe_joint: -1.0, lh_hfe_joint: -0.5, lh_kfe_joint: 1.0}
  configs:
    A: {lf_haa_joint: -90deg, lf_hfe_joint: 10deg, lf_kfe_joint: -20deg,
        rh_haa_joint: -90deg, rh_hfe_joint: -10deg, rh_kfe_joint: 20deg}
    B: {lf_haa_joint: -90deg, lf_hfe_joint: 70deg, lf_kfe_joint: -140deg,
        rh_haa_joint: -90deg, rh_hfe_joint: -70deg, rh_kfe_joint: 140deg}
    C: {lf_haa_joint: 0deg, lf_hfe_joint: 60deg, lf_kfe_joint: -120deg,
        rh_haa_joint: 0deg, rh_hfe_joint: -60deg, rh_kfe_joint: 120deg}
  describe:
    A: legs extended, pointing sideways
    B: legs retracted, pointing sideways
    C: legs partly retracted, pointing down
