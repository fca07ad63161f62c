# Bounds under physical limits the paper leaves out: an ankle torque limit (the run fails when a strategy
# needs more, or the plant saturates) and a friction coefficient.  `balance-opt study studies/beyond/limits.yaml`
suite: limits
description: Bounds under ankle torque limits (fail or saturate) and friction coefficients 0.5-1.0, per strategy
studies:
  - limits/ankle_torque.yaml
  - limits/friction.yaml
out: results/beyond/limits
