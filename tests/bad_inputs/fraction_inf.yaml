# expect: trajectories[0].push_from.fraction: must be a finite number
study: case
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr], tol: 0.05, check: false}
simulation: {horizon: 1.0}
optimiser: {starts: 1}
trajectories: [{pose: effort, strategies: [lqr], push_from: {strategy: lqr, fraction: .inf}, samples: false}]
