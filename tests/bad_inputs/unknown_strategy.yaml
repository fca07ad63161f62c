# expect: unknown strategy 'xyz'
study: case
heights: [0.76]
poses: [effort]
bounds: {strategies: [xyz]}
