# expect: optimiser.starts: must be a whole number >= 1
study: case
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr], tol: 0.05, check: false}
simulation: {horizon: 1.0}
optimiser: {starts: 0}
