# A small version of the paper's study that runs in about 25 s on two cores (README, Quick start):
# two CoM heights, every pose criterion with 2 optimiser starts, a 3 s horizon,
# and one figure of each family.  `balance-opt study studies/quick.yaml --out out/quick`
study: quick
description: Small version of studies/paper.yaml (2 heights, 2 starts, 3 s horizon); every figure family.
robot: atlas
heights: [0.66, 0.86]
poses: [effort, robust-lqr, robust-atr, robust-utr]
bounds:
  strategies: [lqr, atr, utr, mnp]
  locked: [lqr, atr]
  tol: 0.02
simulation: {horizon: 3.0, dt: 0.001}
optimiser: {starts: 2, seed: 0, refine: 1, opt_tol: 0.005, max_iter: 10}
trajectories:
  # Fig. 5: the paper's push at y_CoM = 0.76 m, and one between the LQR bound and the ATR/UTR bounds
  - {pose: effort, heights: [0.76], strategies: [lqr, atr, utr, mnp], pushes: [45, 40], sample_every: 5}
  # Fig. 7b: pushes equal to the unlocked LQR bound p+, for unlocked LQR and locked ATR
  - {pose: effort, strategies: [lqr], push_from: {strategy: lqr, side: plus}, samples: false}
  - {pose: effort, strategies: [atr], locked: true, push_from: {strategy: lqr, side: plus}, samples: false}
figures: [fig4a, fig4b, fig4c, fig4d, fig4e, fig4f, fig5, fig6, fig7a, fig7b]
out: out/quick
