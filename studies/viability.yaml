# How close to the best possible: the certified viability bound (the largest push from which some admissible
# torque history recovers, found by optimal control and certified by a tracking law in the 1 ms simulation)
# at the least-effort and every robust pose of Fig. 4, without torque limits and with |tau_i| <= 300 N m,
# beside the strategies' bounds under the same criteria. Fig. 5's pose is the least-effort pose at 0.76 m.
# The strategies' runs at their own bounds at Fig. 5's pose are kept beside the optimal recoveries, for the
# figure that sets the two side by side (viability_recovery).
#   balance-opt study studies/viability.yaml        (38 minutes on 2 cores at its last run)
study: viability
description: Certified viability bounds by optimal control at the poses of Fig. 4, with and without torque limits.
heights: {start: 0.56, stop: 0.96, step: 0.05}
poses: [effort, robust-lqr, robust-atr, robust-utr, robust-mnp]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
robot: atlas
simulation: {horizon: 4.0, dt: 0.001, control_period: null}
criteria:                     # the paper's failure criteria, as in fig4.yaml
  cop_in_rot: [lqr]
  fall_angle: 1.5707963267948966
  lift_off: true
  alpha_range: true
  success: final
  q_tol: 0.01
  dq_tol: 0.05
optimiser: {starts: 16, seed: 0, refine: 2, opt_tol: 0.001, max_iter: 25}
trajectories:                 # each strategy at its own bound at Fig. 5's pose (the least-effort pose at 0.76 m)
  - {pose: effort, heights: [0.76], strategies: [lqr], push_from: {strategy: lqr, side: plus}, sample_every: 10}
  - {pose: effort, heights: [0.76], strategies: [lqr], push_from: {strategy: lqr, side: minus}, sample_every: 10}
  - {pose: effort, heights: [0.76], strategies: [atr], push_from: {strategy: atr, side: plus}, sample_every: 10}
  - {pose: effort, heights: [0.76], strategies: [atr], push_from: {strategy: atr, side: minus}, sample_every: 10}
  - {pose: effort, heights: [0.76], strategies: [utr], push_from: {strategy: utr, side: plus}, sample_every: 10}
  - {pose: effort, heights: [0.76], strategies: [utr], push_from: {strategy: utr, side: minus}, sample_every: 10}
  - {pose: effort, heights: [0.76], strategies: [mnp], push_from: {strategy: mnp, side: plus}, sample_every: 10}
  - {pose: effort, heights: [0.76], strategies: [mnp], push_from: {strategy: mnp, side: minus}, sample_every: 10}
viability:                    # at Fig. 4's nine heights
  - name: free                # no torque limit (the paper's setting)
  - name: limited             # every joint limited to 300 N m; the strategies saturate there
    criteria: {torque_limit: [300, 300, 300], torque_limit_action: saturate}
figures: [fig4c, fig4d, fig4e, fig4f, viability_share, viability_recovery]
out: results/viability
