# Pushes beyond the paper's impulse at the CoM: force pulses of 5 ms to 0.3 s (bounds as the pulse's impulse
# F * duration), and impulses at the pelvis and at the shoulder.  `balance-opt study studies/beyond/pushes.yaml`
suite: pushes
description: Bounds from impulsive to 0.3 s pulses at the CoM, and for pushes at the pelvis and the shoulder
studies:
  - pushes/duration.yaml
  - pushes/point.yaml
out: results/beyond/pushes
