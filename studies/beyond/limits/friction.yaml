study: friction
description: Friction coefficient mu of the foot on the ground; |f_x| > mu f_y is a slip
robot: atlas
heights: [0.66, 0.76, 0.86]
poses: [effort]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
sweep:
  criteria.mu: [0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
