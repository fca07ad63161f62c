# Foot size: the paper's closing conjecture is that ATR beats UTR on a small base of support and UTR beats
# ATR on a large one. The RoT is what the law and the failure criterion use (the support polygon enters
# neither), so a foot of toe length L with a safety margin m is the RoT edge L - m: this study sweeps the
# RoT's heel and toe edges, which covers every foot and margin.  `balance-opt study studies/beyond/foot.yaml`
study: foot
description: Bounds against the RoT's heel and toe edges (foot size and safety margin), least-effort poses at three heights
robot: foot/atlas_wide_foot.yaml
heights: [0.66, 0.76, 0.86]
poses: [effort]
bounds: {strategies: [lqr, atr, utr, mnp], tol: 0.01}
sweep:
  robot.rot[0]: [-0.02, -0.04, -0.06, -0.08, -0.10]
  robot.rot[1]: [0.06, 0.09, 0.12, 0.15, 0.18, 0.21, 0.24, 0.27, 0.30]
out: results/beyond/foot
