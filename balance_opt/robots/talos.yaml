# talos: the sagittal 3-link model of example-robot-data/robots/talos_data/robots/talos_full_v2.urdf, converted by
# balance-opt robot from-urdf (Pinocchio 4.1.0); 'source' records the joints, the
# reference configuration of the locked joints, the approximations and the check against Pinocchio.
source:
  urdf: example-robot-data/robots/talos_data/robots/talos_full_v2.urdf
  package: example-robot-data 6.0.0
  command: balance-opt robot from-urdf $ROBOTS/talos_data/robots/talos_full_v2.urdf
    --name talos --sole leg_left_6_link --joint leg_left_5_joint+leg_right_5_joint
    --joint leg_left_4_joint+leg_right_4_joint --joint leg_left_3_joint+leg_right_3_joint
    --signs 1,-1,1 --torso-forward --names 'shanks,thighs,upper body' -o tools/../balance_opt/robots/talos.yaml
  robot: talos
  pinocchio: 4.1.0
  forward: x
  joints:
  - - joint: leg_left_5_joint
      zero: 0.0
      direction: -1
    - joint: leg_right_5_joint
      zero: 0.0
      direction: -1
  - - joint: leg_left_4_joint
      zero: 0.0
      direction: 1
    - joint: leg_right_4_joint
      zero: 0.0
      direction: 1
  - - joint: leg_left_3_joint
      zero: -0.003411685742
      direction: -1
    - joint: leg_right_3_joint
      zero: -0.003411685742
      direction: -1
  joint_map: q_urdf = zero + direction * theta [rad] for each joint of each link
  pose: {}
  pose_note: joints of the URDF not in the chain are locked at these angles [rad];
    those not listed at 0
  urdf_mass: 93.335724
  feet_mass: 5.797466
  mirror_mismatch: 0.0
  pitch_axis_tilt: 0.0
  ankle_height: 0.107398
  approximations:
  - the feet (5.797 kg of the URDF's 93.336 kg) are fixed to the ground and not modelled
  - 'the model''s CoP is on the plane of the ankle, 0.1074 m above the sole: the CoP
    on the sole is xi - h f_x / f_y (equal at rest)'
  - 'lumped joints lie up to 0.00e+00 m apart in the sagittal plane (0: mirroring
    is exact)'
  - 'the chain''s joint axes are up to 0.00e+00 rad off the pitch axis (0: the chain
    is exactly planar)'
  pinocchio_check:
    samples: 20
    spread_rad: 0.5
    M: 7.645e-12
    Phi: 8.968e-11
    com: 1.044e-13
    other_foot: 1.11e-16
    note: 'largest |planar - Pinocchio| over random theta in [-0.5, 0.5] rad: M [kg
      m^2], Phi [N m], CoM [m]; other_foot [m/rad]: motion of a mirrored foot (0:
      lumping exact)'
name: talos
gravity: 9.81
foot:
- -0.11628
- 0.10455
rot:
- -0.10628
- 0.09455
links:
- name: shanks
  mass: 7.519902
  inertia: 0.07197813942
  length: 0.32500000000000007
  com: 0.2090539800000002
  com_perp: 0.013177169999999998
  sign: 1
  lower: -0.68
  upper: 1.27
- name: thighs
  mass: 12.479742
  inertia: 0.27296278692
  length: 0.38
  com: 0.19660436000000003
  com_perp: 0.005852300000000001
  sign: -1
  lower: 0.0
  upper: 2.618
- name: upper body
  mass: 67.53861400000001
  inertia: 3.5326965657007463
  length: 0.6699560204221184
  com: 0.3349780102110592
  sign: 1
  lower: -0.703411685741596
  upper: 2.091588314258404
constraints:
- coeffs:
  - 1.0
  - -1.0
  - 1.0
  min: 0.0
