study: gravity
description: The value of g
poses: [effort]
heights: [0.76]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
trajectories:
  - {pose: effort, strategies: [lqr, atr, utr, mnp], pushes: [45], samples: false}
robot: atlas
sweep:
  robot.gravity: [9.78, 9.8, 9.80665, 9.81, 9.83]
