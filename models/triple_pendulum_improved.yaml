# Triple pendulum, improved design (IJRR 2016 Sec. 7.1, Fig. 8)
schema: 1
model: triple_pendulum_improved.xml
up: [0, 0, 1]
contact: {type: point, joint: q1}
actuated: [q2, q3]
virtual_joints:
  both: {q2: 1.0, q3: 1.0}       # both joints together, 1:1
  opposed: {q2: 1.0, q3: -1.0}
metric: {norm: inf}
parameters:
  link1_length: {body: link2, field: pos, index: 2}
  link2_length: {body: link3, field: pos, index: 2}
  mass1: {body: link1, field: mass}
  mass2: {body: link2, field: mass}
  mass3: {body: link3, field: mass}
check:
  # joint 2 balances with |G_omega| >= 0.1 over a region of upright, reachable configurations
  - {name: "joint 2 gain in the working region", joint: q2, gain: G_omega,
     over: {q2: "0:1.5:31", q3: "-1:1:41"}, max: -0.1}
  - {name: "joint 3 never changes sign near straight", joint: q3, gain: G_omega,
     over: {q2: "0:1:21", q3: "-0.5:0.5:21"}, no_sign_change: true}
  - {name: "best combination", joint: best, gain: G_omega,
     over: {q2: "0:1.5:31", q3: "-1:1:41"}, max: -0.2}
