# expect: is a folder, not a robot YAML file
study: case
robot: .
heights: [0.76]
poses: [effort]
