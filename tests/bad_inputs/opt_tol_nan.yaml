# expect: optimiser.opt_tol: must be a finite number
study: case
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr]}
optimiser: {opt_tol: .nan}
