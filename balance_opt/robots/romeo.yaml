# romeo: the sagittal 3-link model of example-robot-data/robots/romeo_description/urdf/romeo.urdf, converted by
# balance-opt robot from-urdf (Pinocchio 4.1.0); 'source' records the joints, the
# reference configuration of the locked joints, the approximations and the check against Pinocchio.
source:
  urdf: example-robot-data/robots/romeo_description/urdf/romeo.urdf
  package: example-robot-data 6.0.0
  command: balance-opt robot from-urdf $ROBOTS/romeo_description/urdf/romeo.urdf
    --name romeo --sole l_ankle --joint LAnklePitch+RAnklePitch --joint LKneePitch+RKneePitch
    --joint LHipPitch+RHipPitch --signs 1,-1,1 --torso-forward --names 'shanks,thighs,upper
    body' -o tools/../balance_opt/robots/romeo.yaml
  robot: romeo
  pinocchio: 4.1.0
  forward: x
  joints:
  - - joint: LAnklePitch
      zero: 0.0
      direction: -1
    - joint: RAnklePitch
      zero: 0.0
      direction: -1
  - - joint: LKneePitch
      zero: 0.0
      direction: 1
    - joint: RKneePitch
      zero: 0.0
      direction: 1
  - - joint: LHipPitch
      zero: 0.12392550202
      direction: -1
    - joint: RHipPitch
      zero: 0.12392550202
      direction: -1
  joint_map: q_urdf = zero + direction * theta [rad] for each joint of each link
  pose: {}
  pose_note: joints of the URDF not in the chain are locked at these angles [rad];
    those not listed at 0
  urdf_mass: 40.52937
  feet_mass: 3.1447
  mirror_mismatch: 0.0
  pitch_axis_tilt: 0.0
  ankle_height: 0.06748
  approximations:
  - the feet (3.145 kg of the URDF's 40.529 kg) are fixed to the ground and not modelled
  - 'the model''s CoP is on the plane of the ankle, 0.0675 m above the sole: the CoP
    on the sole is xi - h f_x / f_y (equal at rest)'
  - 'lumped joints lie up to 0.00e+00 m apart in the sagittal plane (0: mirroring
    is exact)'
  - 'the chain''s joint axes are up to 0.00e+00 rad off the pitch axis (0: the chain
    is exactly planar)'
  pinocchio_check:
    samples: 20
    spread_rad: 0.5
    M: 1.624e-12
    Phi: 2.207e-11
    com: 6.017e-14
    other_foot: 1.11e-16
    note: 'largest |planar - Pinocchio| over random theta in [-0.5, 0.5] rad: M [kg
      m^2], Phi [N m], CoM [m]; other_foot [m/rad]: motion of a mirrored foot (0:
      lumping exact)'
name: romeo
gravity: 9.81
foot:
- -0.088924
- 0.1554
rot:
- -0.078924
- 0.1454
links:
- name: shanks
  mass: 5.22126
  inertia: 0.1099326
  length: 0.29000000000000004
  com: 0.16742
  com_perp: -0.00532
  sign: 1
  lower: -0.785398
  upper: 0.523599
- name: thighs
  mass: 8.6787
  inertia: 0.267954
  length: 0.32000000000000006
  com: 0.16917000000000004
  com_perp: -0.00971
  sign: -1
  lower: 0.0
  upper: 2.00713
- name: upper body
  mass: 23.484710000000003
  inertia: 1.4049648122835603
  length: 0.5738244352861832
  com: 0.2869122176430916
  sign: 1
  lower: -0.2775004979796662
  upper: 1.8343455020203339
constraints:
- coeffs:
  - 1.0
  - -1.0
  - 1.0
  min: 0.0
