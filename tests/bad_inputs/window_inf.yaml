# expect: criteria.window: must be a finite number
study: case
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr], tol: 0.05, check: false}
simulation: {horizon: 1.0}
optimiser: {starts: 1}
criteria: {success: window, window: .inf}
