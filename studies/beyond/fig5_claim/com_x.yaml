study: com_x
description: The CoM x of the least-effort setpoint at y_CoM = 0.76 m (the effort is very flat in it)
poses: [{criterion: effort, x_com: 0.026}]
heights: [0.76]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
trajectories:
  - {pose: effort, strategies: [lqr, atr, utr, mnp], pushes: [45], samples: false}
robot: atlas
sweep:
  poses[0].x_com: [-0.02, -0.01, 0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08]
