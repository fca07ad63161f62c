study: ankle_torque
description: Ankle torque limit [N m] (knee and hip unlimited); fail when a strategy needs more, or saturate
robot: atlas
heights: [0.66, 0.76, 0.86]
poses: [effort]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
sweep:
  criteria.torque_limit_action: [fail, saturate]
  criteria.torque_limit: [[120, null, null], [160, null, null], [200, null, null], [250, null, null], [300, null, null], [400, null, null]]
