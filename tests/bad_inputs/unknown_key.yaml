# expect: simulation.horizont: unknown key
study: case
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr], tol: 0.05, check: false}
optimiser: {starts: 1}
simulation: {horizont: 1.0}
