# expect: twice
study: case
heights: [0.76, 0.76000000000001]
poses: [effort]
