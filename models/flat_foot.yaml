# The ellipse-foot leg standing on a flat sole 0.2 m long on compliant ground (IJRR Sec. 3,
# Fig. 3): equivalent to a rolling foot of radius K l^2 / (m g) about the sole centre.
schema: 1
model: ellipse_foot.xml
contact:
  type: area
  joints: [x, z, roll]
  foot: {body: leg, size: [0.2], center: [0.02, 0, -0.01]}
  stiffness: 2000.0
actuated: [hip]
