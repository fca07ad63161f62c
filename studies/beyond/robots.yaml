# Beyond the paper: the Atlas model, three converted humanoids (example-robot-data 6.0.0) and a
# 75 kg, 1.78 m man, each at 0.70/0.80/0.90 of its upright CoM height.
#   balance-opt study studies/beyond/robots.yaml
suite: beyond-robots
description: Least-effort and robust poses and the bounds of LQR, ATR, UTR and MNP for Atlas, Talos, G1, Romeo and a person.
studies: [robots/atlas.yaml, robots/talos.yaml, robots/g1.yaml, robots/romeo.yaml, robots/human.yaml]
out: results/beyond/robots
