# expect: step must be > 0 m
study: case
heights: {start: 0.7, stop: 0.8, step: -0.01}
poses: [effort]
