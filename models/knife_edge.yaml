# 3D knife edge (line contact along world x): planar formulas about the edge.
schema: 1
model: knife_edge.xml
contact: {type: line, joint: edge}
actuated: [hip, shoulder]
