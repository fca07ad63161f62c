study: rot_edge
description: The RoT's toe edge (the paper's 0.18 m; the foot's toe is at 0.20 m)
poses: [effort]
heights: [0.76]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
trajectories:
  - {pose: effort, strategies: [lqr, atr, utr, mnp], pushes: [45], samples: false}
robot: atlas
sweep:
  robot.rot[1]: [0.17, 0.175, 0.18, 0.185, 0.19, 0.195, 0.2]
