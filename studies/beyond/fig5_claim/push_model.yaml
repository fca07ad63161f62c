study: push_model
description: The impulse model - at the CoM (J_com^T p, the paper's) or at a point of the chain at a given height
poses: [effort]
heights: [0.76]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
trajectories:
  - {pose: effort, strategies: [lqr, atr, utr, mnp], pushes: [45], samples: false}
robot: atlas
sweep:
  perturbation.height: [0.5, 0.6, 0.7, 0.76, 0.8, 0.9, 1.0, 1.1]
