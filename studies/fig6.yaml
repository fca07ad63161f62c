# Fig. 6: the smaller admissible impulse min(p+, -p-) of ATR, UTR and MNP over the steady-state
# effort of least-effort, ATR-robust, UTR-robust and MNP-robust poses. Same tasks as fig4.yaml (shared
# when both run in one suite).
study: fig6
description: Paper Fig. 6 - min(p+, -p-) over steady-state effort.
heights: {start: 0.56, stop: 0.96, step: 0.05}
poses: [effort, robust-atr, robust-utr, robust-mnp]
bounds: {strategies: [atr, utr, mnp], tol: 0.01}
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
optimiser: {starts: 16, seed: 0, refine: 2, opt_tol: 0.001, max_iter: 25, scan: 200}  # scan: the certificate
figures: [fig6]
out: results/fig6
