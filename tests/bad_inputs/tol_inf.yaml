# expect: bounds.tol: must be a finite number
study: case
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr], tol: .inf}
simulation: {horizon: 1.0}
