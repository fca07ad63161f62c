# expect: simulation: horizon/dt
study: case
heights: [0.76]
poses: [effort]
simulation: {horizon: 1.0e+300}
