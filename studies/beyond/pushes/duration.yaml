study: duration
description: A horizontal force pulse at the CoM of the given duration [s]; p is its impulse F * duration
robot: atlas
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
perturbation: {kind: pulse, duration: 0.1}
sweep:
  perturbation.duration: [0.005, 0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3]
