# g1: the sagittal 3-link model of example-robot-data/robots/g1_description/urdf/g1_29dof_rev_1_0.urdf, converted by
# balance-opt robot from-urdf (Pinocchio 4.1.0); 'source' records the joints, the
# reference configuration of the locked joints, the approximations and the check against Pinocchio.
source:
  urdf: example-robot-data/robots/g1_description/urdf/g1_29dof_rev_1_0.urdf
  package: example-robot-data 6.0.0
  command: balance-opt robot from-urdf $ROBOTS/g1_description/urdf/g1_29dof_rev_1_0.urdf
    --name g1 --sole left_ankle_roll_link --joint left_ankle_pitch_joint+right_ankle_pitch_joint
    --joint left_knee_joint+right_knee_joint --joint left_hip_pitch_joint+right_hip_pitch_joint
    --signs 1,-1,1 --torso-forward --names 'shanks,thighs,upper body' -o tools/../balance_opt/robots/g1.yaml
  robot: g1_29dof_rev_1_0
  pinocchio: 4.1.0
  forward: x
  joints:
  - - joint: left_ankle_pitch_joint
      zero: 0.0
      direction: -1
    - joint: right_ankle_pitch_joint
      zero: 0.0
      direction: -1
  - - joint: left_knee_joint
      zero: 6.910654e-06
      direction: 1
    - joint: right_knee_joint
      zero: 6.910654e-06
      direction: 1
  - - joint: left_hip_pitch_joint
      zero: 0.093091175642
      direction: -1
    - joint: right_hip_pitch_joint
      zero: 0.093091175642
      direction: -1
  joint_map: q_urdf = zero + direction * theta [rad] for each joint of each link
  pose: {}
  pose_note: joints of the URDF not in the chain are locked at these angles [rad];
    those not listed at 0
  urdf_mass: 33.34114202
  feet_mass: 1.364
  mirror_mismatch: 0.0
  pitch_axis_tilt: 0.0
  ankle_height: 0.052558
  approximations:
  - the feet (1.364 kg of the URDF's 33.341 kg) are fixed to the ground and not modelled
  - 'the model''s CoP is on the plane of the ankle, 0.0526 m above the sole: the CoP
    on the sole is xi - h f_x / f_y (equal at rest)'
  - 'lumped joints lie up to 0.00e+00 m apart in the sagittal plane (0: mirroring
    is exact)'
  - 'the chain''s joint axes are up to 0.00e+00 rad off the pitch axis (0: the chain
    is exactly planar)'
  pinocchio_check:
    samples: 20
    spread_rad: 0.5
    M: 2.629e-13
    Phi: 3.314e-12
    com: 9.381e-15
    other_foot: 1.11e-16
    note: 'largest |planar - Pinocchio| over random theta in [-0.5, 0.5] rad: M [kg
      m^2], Phi [N m], CoM [m]; other_foot [m/rad]: motion of a mirrored foot (0:
      lumping exact)'
name: g1
gravity: 9.81
foot:
- -0.055
- 0.125
rot:
- -0.045
- 0.115
links:
- name: shanks
  mass: 3.864
  inertia: 0.022554
  length: 0.30001
  com: 0.17927000000000004
  com_perp: 0.005457
  sign: 1
  lower: -0.5236
  upper: 0.87267
- name: thighs
  mass: 9.144
  inertia: 0.1544785023948001
  length: 0.33659575243024875
  com: 0.17747441754569332
  com_perp: 0.021474684469731355
  sign: -1
  lower: -0.08727391065399435
  upper: 2.8797930893460055
- name: upper body
  mass: 18.96914202
  inertia: 0.48754387969757557
  length: 0.4869031636686401
  com: 0.24345158183432006
  sign: 1
  lower: -2.786708824357921
  upper: 2.623791175642079
constraints:
- coeffs:
  - 1.0
  - -1.0
  - 1.0
  min: 0.0
