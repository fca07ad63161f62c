# expect: pushes lists the impulse 40.0 kg m/s twice
study: case
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr], tol: 0.05, check: false}
optimiser: {starts: 1}
simulation: {horizon: 1.0}
trajectories: [{pose: effort, strategies: [lqr], pushes: [40, 12.5, 40]}]
