# expect: heights[1]: must be a finite number
study: case
heights: [0.76, .nan]
poses: [effort]
