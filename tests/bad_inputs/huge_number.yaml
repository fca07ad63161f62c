# expect: simulation.horizon: 1e+300 s is over 60 s
study: case
heights: [0.76]
poses: [effort]
simulation: {horizon: 1.0e+300}
