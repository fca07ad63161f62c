# expect-ok: 4 trajectories
# pushes that agree to 6 digits are still four pushes
study: case
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr], tol: 0.05, check: false}
optimiser: {starts: 1}
simulation: {horizon: 1.0}
trajectories: [{pose: effort, strategies: [lqr], pushes: [12.3456789, 12.3456781, 40, 40.000001]}]
