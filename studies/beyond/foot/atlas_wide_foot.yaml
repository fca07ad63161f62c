# The paper's Atlas (Table I) on a support polygon [-0.15, 0.40] m, wide enough for every RoT of
# studies/beyond/foot.yaml (the polygon itself enters neither the dynamics nor a failure criterion).
name: atlas-wide-foot
gravity: 9.81
foot:
- -0.15
- 0.4
rot:
- -0.04
- 0.18
links:
- name: shanks
  mass: 8.934
  inertia: 0.163
  length: 0.422
  com: 0.23
  sign: 1
  lower: 0.0
  upper: 1.5707963267948966
- name: thighs
  mass: 17.093
  inertia: 0.311
  length: 0.424
  com: 0.199
  sign: -1
  lower: 0.0
  upper: 3.141592653589793
- name: torso
  mass: 61.99
  inertia: 3.42
  length: 0.752
  com: 0.322
  sign: 1
  lower: 0.0
  upper: 3.141592653589793
constraints:
- coeffs:
  - 1.0
  - -1.0
  - 1.0
  min: 0.0
