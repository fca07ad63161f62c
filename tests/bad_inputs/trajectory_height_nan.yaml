# expect: trajectories[0].heights[0]: must be a finite number
study: case
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr], tol: 0.05, check: false}
simulation: {horizon: 1.0}
optimiser: {starts: 1}
trajectories: [{pose: effort, heights: [.nan], strategies: [lqr], pushes: [10]}]
