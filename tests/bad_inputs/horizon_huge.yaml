# expect: RK4 steps per push; at most
study: case
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr], tol: 0.05, check: false}
optimiser: {starts: 1}
simulation: {horizon: 60, dt: 1.0e-6}
