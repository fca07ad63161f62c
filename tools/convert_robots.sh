#!/bin/sh
# Convert the humanoids of example-robot-data 6.0.0 to the robot YAML files shipped in balance_opt/robots/.
# Needs: pip install 'balance-opt[robots]'   (Pinocchio and example-robot-data==6.0.0)
# Each: both legs lumped by mirroring, every other joint locked at 0 rad, the paper's joint signs
# (ankle lean, knee flexion, hip flexion positive), the top link kept upright or leaning forward.
set -e
PY=${PYTHON:-python}
ROBOTS=$($PY -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")/cmeel.prefix/share/example-robot-data/robots
OUT=$(dirname "$0")/../balance_opt/robots
convert() {  # name urdf sole ankles knees hips
    $PY -m balance_opt robot from-urdf "$ROBOTS/$2" --name "$1" --sole "$3" \
        --joint "$4" --joint "$5" --joint "$6" --signs 1,-1,1 --torso-forward \
        --names "shanks,thighs,upper body" -o "$OUT/$1.yaml"
    sed -i "s#$ROBOTS/#\$ROBOTS/#g" "$OUT/$1.yaml"  # the command as written here, not this machine's path
}
convert talos talos_data/robots/talos_full_v2.urdf leg_left_6_link \
    leg_left_5_joint+leg_right_5_joint leg_left_4_joint+leg_right_4_joint leg_left_3_joint+leg_right_3_joint
convert g1 g1_description/urdf/g1_29dof_rev_1_0.urdf left_ankle_roll_link \
    left_ankle_pitch_joint+right_ankle_pitch_joint left_knee_joint+right_knee_joint left_hip_pitch_joint+right_hip_pitch_joint
convert romeo romeo_description/urdf/romeo.urdf l_ankle \
    LAnklePitch+RAnklePitch LKneePitch+RKneePitch LHipPitch+RHipPitch
