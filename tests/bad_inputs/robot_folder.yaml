# expect: robot: '.' is neither a built-in robot
study: case
robot: .
heights: [0.76]
poses: [effort]
