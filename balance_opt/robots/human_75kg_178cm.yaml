# A 75 kg, 1.78 m man, 3 links: balance_opt.robot.human.human(75, 1.78, "male", 3) (de Leva 1996; see source).
source:
  table: 'de Leva (1996), J. Biomech. 29(9):1223-1230, Tables 1 and 4; ankle height
    and foot length: Winter (2009), Fig. 4.1'
  mass: 75.0
  height: 1.78
  sex: male
  segments: 3
  feet_mass: 2.055
  ankle_height: 0.06942
  approximations:
  - the feet are fixed to the ground and not modelled
  - the arms hang from the cervicale height; every CoM is on its segment's joint line
  - the ankle is above 0.25 of the foot length from the heel (an assumption)
name: human-75kg-178cm
gravity: 9.81
foot:
- -0.06764
- 0.20292
rot:
- -0.04764
- 0.18292
links:
- name: shanks
  mass: 6.495
  inertia: 0.08315367307362168
  length: 0.443721998851235
  com: 0.2458663595634693
  sign: 1
  lower: -0.7853981633974483
  upper: 1.5707963267948966
- name: thighs
  mass: 21.240000000000002
  inertia: 0.4283760960535096
  length: 0.4316576680068926
  com: 0.2548938529580701
  sign: -1
  lower: 0.0
  upper: 2.5132741228718345
- name: HAT
  mass: 45.209999999999994
  inertia: 2.5008011935291816
  length: 0.865155657668007
  com: 0.3526267713314889
  sign: 1
  lower: -0.5235987755982988
  upper: 1.5707963267948966
constraints:
- coeffs:
  - 1.0
  - -1.0
  - 1.0
  min: 0.0
