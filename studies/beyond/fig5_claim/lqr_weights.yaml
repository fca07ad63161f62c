study: lqr_weights
description: The LQR weight structure - Q and R on relative joint angles (Eq. 1 as written) or on absolute link angles
poses: [effort]
heights: [0.76]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
trajectories:
  - {pose: effort, strategies: [lqr, atr, utr, mnp], pushes: [45], samples: false}
robot: atlas
sweep:
  lqr.coordinates: [relative, absolute]
