# expect: robot.links[0].mass: must be a finite number
study: case
robot: {name: r, foot: [-0.05, 0.2], rot: [-0.04, 0.18], links: [{mass: .inf, inertia: 1.0, length: 1.0, com: 0.5}]}
heights: [0.5]
poses: [effort]
