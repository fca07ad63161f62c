# expect: simulation.dt: must be a finite number
study: case
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr], tol: 0.05, check: false}
optimiser: {starts: 1}
simulation: {horizon: 1.0, dt: .nan}
