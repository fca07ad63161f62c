# expect: trajectories[0].pushes[0]: must be a finite number
study: case
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr], tol: 0.05, check: false}
optimiser: {starts: 1}
simulation: {horizon: 1.0}
trajectories: [{pose: effort, strategies: [lqr], pushes: [.inf]}]
