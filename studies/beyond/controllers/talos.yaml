# talos: the bounds of every default law (controller) under every strategy at the least-effort poses of
# 0.70/0.80/0.90 of its upright CoM height (as studies/beyond/robots),
# for four default laws x two pushes x model error or not x delay or not (32 swept points).
# Part of studies/beyond/controllers.yaml (results in results/beyond/controllers/).
study: controllers-talos
description: talos - LQR, QP, DCM and hip/CMP default laws under LQR/ATR/UTR/MNP; impulse or 20 ms pulse, 10 % mass/CoM error, 5 ms delay.
robot: talos
heights: [0.626, 0.716, 0.805]
poses: [effort]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
simulation: {horizon: 4.0, dt: 0.001, control_period: null}
criteria:                     # the paper's failure criteria, but the CoP test counts for every law:
  cop_in_rot: [lqr, atr, utr, mnp]  # a law fails once the plant's true CoP leaves the RoT (by > cop_tol)
  cop_tol: 1.0e-6             # [m] 1 um: a CoP held on the edge is not failed by round-off
  fall_angle: 1.5707963267948966
  lift_off: true
  alpha_range: true
  success: final
  settle_at: rest             # a plant with model error counts as recovered at rest at its own rest pose
  q_tol: 0.01
  dq_tol: 0.05
optimiser: {starts: 16, seed: 0, refine: 2, opt_tol: 0.001, max_iter: 25}
sweep:
  controller: [lqr, qp, dcm, hip]
  perturbation: [{kind: impulse}, {kind: pulse, duration: 0.02}]
  plant: [null, {mass: 1.1, com: 1.1}]   # every link 10 % heavier, its CoM 10 % farther from its joint
  simulation.delay: [0.0, 0.005]
figures: []
out: results/beyond/controllers/talos
