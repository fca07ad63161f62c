# Fig. 5: torques, CoP and CoM x over time after the paper's push of 45 kg m/s at
# y_CoM = 0.76 m (least-effort pose), LQR, ATR, UTR and MNP (not in the paper). In this model ATR and UTR do not
# survive 45 kg m/s at that pose (their bounds are about 44 and 41 kg m/s), so the figure is
# also drawn at 40 kg m/s, between the LQR bound (about 25) and theirs.
study: fig5
description: Paper Fig. 5 - trajectories for 45 (and 40) kg m/s at y_CoM = 0.76 m, least-effort pose.
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
trajectories:
  - {pose: effort, strategies: [lqr, atr, utr, mnp], pushes: [45, 40], sample_every: 5}
robot: atlas
simulation: {horizon: 4.0, dt: 0.001, control_period: null}
criteria:                     # what counts as surviving a push (README: "Failure criteria")
  cop_in_rot: [lqr]           # the paper's failure: the default law needs a CoP outside the RoT
  fall_angle: 1.5707963267948966
  lift_off: true              # f_y <= 0 fails (the foot would leave the ground)
  alpha_range: true           # UTR: the needed alpha leaves [0, 1]
  success: final              # at rest at the horizon: |q - q_ref| < q_tol, |dq| < dq_tol
  q_tol: 0.01
  dq_tol: 0.05
optimiser: {starts: 16, seed: 0, refine: 2, opt_tol: 0.001, max_iter: 25}
figures: [fig5]
out: results/fig5
