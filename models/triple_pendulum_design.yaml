# Automated design of the triple pendulum (IJRR 2016 Sec. 7.1): start from the initial design,
# free link lengths and masses with the total length (0.9 m) and total mass (1.5 kg) fixed.
#   velgain optimize -s triple_pendulum_design --plot before_after.png
schema: 1
model: triple_pendulum_initial.xml
contact: {type: point, joint: q1}
actuated: [q2, q3]
parameters:
  # a link's length moves both the next joint and the point mass at the link's end
  L1: {body: link2, field: pos, index: 2, bounds: [0.1, 0.6],
       also: [{body: link1, field: ipos, index: 2}]}
  L2: {body: link3, field: pos, index: 2, bounds: [0.1, 0.6],
       also: [{body: link2, field: ipos, index: 2}]}
  L3: {body: link3, field: ipos, index: 2, bounds: [0.1, 0.6]}
  m1: {body: link1, field: mass, bounds: [0.1, 1.2]}
  m2: {body: link2, field: mass, bounds: [0.1, 1.2]}
  m3: {body: link3, field: mass, bounds: [0.1, 1.2]}
optimize:
  joints: [q2, q3]
  regions:
    - {over: {q2: "0:3.1416:13", q3: "-3.1416:3.1416:25"}, weight: 1.0}
  objective: mean
  cap: 0.5
  sign_penalty: 1.0
  sums:
    - {of: [L1, L2, L3], equals: 0.9}
    - {of: [m1, m2, m3], equals: 1.5}
  method: nelder-mead
  maxiter: 300
