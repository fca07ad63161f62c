# Fig. 7a/b: at each least-effort pose, bounds of LQR with unlocked joints against LQR, ATR
# and MNP on the joint-locked (knee and hip) one-link model (with one joint ATR, UTR and MNP
# are the same law, so MNP's locked bounds repeat ATR's: a check), and the recovery effort of locked
# ATR and unlocked LQR for pushes equal to the unlocked LQR bound p+.
study: fig7
description: Paper Fig. 7a/b - joint-locked ATR vs unlocked LQR, bounds and recovery effort.
heights: {start: 0.56, stop: 0.96, step: 0.05}
poses: [effort]
bounds: {strategies: [lqr], locked: [lqr, atr, mnp], tol: 0.01}
trajectories:
  - {pose: effort, strategies: [lqr], push_from: {strategy: lqr, side: plus}, samples: false}
  - {pose: effort, strategies: [atr], locked: true, push_from: {strategy: lqr, side: plus}, samples: false}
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
figures: [fig7a, fig7b]
out: results/fig7
