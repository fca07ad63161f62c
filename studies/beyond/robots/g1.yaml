# g1: least-effort and robust poses and the bounds of every strategy at CoM heights of
# 0.70, 0.80 and 0.90 of its upright CoM height (0.680 m), comparable across robots.
# Part of studies/beyond/robots.yaml (results in results/beyond/robots/).
study: beyond-g1
description: g1 - poses and bounds of LQR, ATR, UTR and MNP at 0.70/0.80/0.90 of the upright CoM height.
robot: g1
heights: [0.476, 0.544, 0.612]
poses: [effort, robust-lqr, robust-atr, robust-utr, robust-mnp]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
simulation: {horizon: 4.0, dt: 0.001, control_period: null}
optimiser: {starts: 16, seed: 0, refine: 2, opt_tol: 0.001, max_iter: 25}
figures: [fig4a, fig4d]
out: results/beyond/robots/g1
