study: point
description: A horizontal impulse at a point of the torso (link 3) at this distance [m] above the hip; 0 is the pelvis, 0.5 the shoulder
robot: atlas
heights: [0.66, 0.76, 0.86]
poses: [effort]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
perturbation: {link: 3, offset: 0.0}
sweep:
  perturbation.offset: [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
