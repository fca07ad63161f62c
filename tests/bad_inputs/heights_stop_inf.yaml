# expect: heights.stop: must be a finite number
study: case
heights: {start: 0.7, stop: .inf, step: 0.01}
poses: [effort]
