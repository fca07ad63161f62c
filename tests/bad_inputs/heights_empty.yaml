# expect: heights: needs at least one CoM height
study: case
heights: []
poses: [effort]
