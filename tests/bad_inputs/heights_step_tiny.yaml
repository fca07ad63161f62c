# expect: at most 100000 are allowed
study: case
heights: {start: 0.7, stop: 0.8, step: 1.0e-9}
poses: [effort]
