# expect-ok: 2 poses, 2 bounds
# two heights 4e-5 m apart are two poses (task ids never merge them)
study: case
heights: [0.76, 0.76004]
poses: [effort]
bounds: {strategies: [lqr], tol: 0.05, check: false}
simulation: {horizon: 1.0}
