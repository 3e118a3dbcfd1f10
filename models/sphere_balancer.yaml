# A ballbot-like balancer: a sphere rolling in 3-D (roll3), balancing with a universal joint.
schema: 1
model: sphere_balancer.xml
contact:
  type: rolling
  joints: [x, y, z, roll]
  foot: {body: ball, shape: sphere, radius: 0.15}
actuated: [bx, by]
