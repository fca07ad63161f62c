# Fig. 4a-f: optimal poses per criterion over the CoM height, and the bounds of LQR, ATR,
# UTR and the minimum-norm CoP projection (MNP, not in the paper) at each of them (4c: each
# strategy at its own robust poses).
study: fig4
description: Paper Fig. 4a-f - CoM locations, stick figures and perturbation bounds per pose criterion.
heights: {start: 0.56, stop: 0.96, step: 0.05}
poses: [effort, robust-lqr, robust-atr, robust-utr, robust-mnp]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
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
figures: [fig4a, fig4b, fig4c, fig4d, fig4e, fig4f]
out: results/fig4
