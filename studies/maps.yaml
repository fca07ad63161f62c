# Seeing the dynamics at the Fig. 5 pose (least-effort, y_CoM = 0.76 m): a survival map of push
# magnitude x push point height for every strategy (each row's bisected bounds drawn on it), and an
# animation and filmstrip of the paper's 45 kg m/s push. Part of studies/paper.yaml.
study: maps
description: Survival map (push x push height) and an animation of the 45 kg m/s push at the Fig. 5 pose.
heights: [0.76]
poses: [effort]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
robot: atlas
simulation: {horizon: 4.0, dt: 0.001, control_period: null}
optimiser: {starts: 16, seed: 0, refine: 2, opt_tol: 0.001, max_iter: 25}
maps:
  - name: fig5_pose_push_height
    strategies: [lqr, atr, utr, mnp]
    axis: height
    values: {start: 0.2, stop: 1.2, step: 0.025}
    pushes: {start: -60, stop: 60, step: 0.5}
animations:
  - {name: fig5_push45, strategies: [lqr, atr, utr, mnp], push: 45, fps: 20, duration: 2.5,
     filmstrip: [0, 0.25, 0.5, 1.0, 2.0]}
out: results/maps
