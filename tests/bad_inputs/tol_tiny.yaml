# expect: below what double precision resolves
study: case
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr], tol: 1.0e-20}
simulation: {horizon: 1.0}
