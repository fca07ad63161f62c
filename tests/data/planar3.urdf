<?xml version="1.0"?>
<!-- A small two-legged humanoid for the tests of balance_opt.urdf: a pelvis root, two legs
     (hip roll, hip pitch, knee, ankle pitch, ankle roll; the right knee axis is -y), a torso on a
     yaw joint, one arm on a roll and a pitch joint, a massless sensor link without an inertial. The
     legs mirror each other in the sagittal plane but not in their masses; every CoM is off its
     joint-to-joint line and every inertia tensor is full. -->
<robot name="planar3">
  <link name="pelvis">
    <inertial>
      <origin xyz="0.012 0.003 0.045" rpy="0 0 0"/>
      <mass value="9.0"/>
      <inertia ixx="0.09" ixy="0.004" ixz="-0.006" iyy="0.07" iyz="0.002" izz="0.1"/>
    </inertial>
  </link>
  <joint name="left_hip_roll" type="revolute">
    <parent link="pelvis"/>
    <child link="left_hip"/>
    <origin xyz="0.0 0.09 -0.06" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="300" velocity="10"/>
  </joint>
  <link name="left_hip">
    <inertial>
      <origin xyz="0.004 0.01 -0.01" rpy="0 0 0"/>
      <mass value="1.1"/>
      <inertia ixx="0.002" ixy="0.0001" ixz="0.0002" iyy="0.0021" iyz="0.0001" izz="0.0019"/>
    </inertial>
  </link>
  <joint name="left_hip_pitch" type="revolute">
    <parent link="left_hip"/>
    <child link="left_thigh"/>
    <origin xyz="0 0 -0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.2" upper="0.6" effort="300" velocity="10"/>
  </joint>
  <link name="left_thigh">
    <inertial>
      <origin xyz="0.018 0.015 -0.16" rpy="0 0 0"/>
      <mass value="6.5"/>
      <inertia ixx="0.11" ixy="0.003" ixz="0.007" iyy="0.105" iyz="-0.002" izz="0.021"/>
    </inertial>
  </link>
  <joint name="left_knee" type="revolute">
    <parent link="left_thigh"/>
    <child link="left_shank"/>
    <origin xyz="0.01 0 -0.42" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="2.4" effort="300" velocity="10"/>
  </joint>
  <link name="left_shank">
    <inertial>
      <origin xyz="-0.012 0.005 -0.18" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.045" ixy="0.0006" ixz="-0.002" iyy="0.044" iyz="0.0008" izz="0.006"/>
    </inertial>
  </link>
  <joint name="left_ankle_pitch" type="revolute">
    <parent link="left_shank"/>
    <child link="left_ankle"/>
    <origin xyz="-0.02 0 -0.41" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.9" upper="0.7" effort="300" velocity="10"/>
  </joint>
  <link name="left_ankle">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0004"/>
    </inertial>
  </link>
  <joint name="left_ankle_roll" type="revolute">
    <parent link="left_ankle"/>
    <child link="left_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" effort="300" velocity="10"/>
  </joint>
  <link name="left_foot">
    <inertial>
      <origin xyz="0.04 0 -0.05" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.002" ixy="0" ixz="0.0003" iyy="0.006" iyz="0" izz="0.007"/>
    </inertial>
    <collision>
      <origin xyz="0.045 0 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.24 0.10 0.03"/></geometry>
    </collision>
  </link>
  <joint name="right_hip_roll" type="revolute">
    <parent link="pelvis"/>
    <child link="right_hip"/>
    <origin xyz="0.0 -0.09 -0.06" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="300" velocity="10"/>
  </joint>
  <link name="right_hip">
    <inertial>
      <origin xyz="0.004 -0.01 -0.01" rpy="0 0 0"/>
      <mass value="1.1770000000000003"/>
      <inertia ixx="0.002" ixy="0.0001" ixz="0.0002" iyy="0.0021" iyz="0.0001" izz="0.0019"/>
    </inertial>
  </link>
  <joint name="right_hip_pitch" type="revolute">
    <parent link="right_hip"/>
    <child link="right_thigh"/>
    <origin xyz="0 0 -0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.2" upper="0.6" effort="300" velocity="10"/>
  </joint>
  <link name="right_thigh">
    <inertial>
      <origin xyz="0.018 -0.015 -0.16" rpy="0 0 0"/>
      <mass value="6.955"/>
      <inertia ixx="0.11" ixy="0.003" ixz="0.007" iyy="0.105" iyz="0.002" izz="0.021"/>
    </inertial>
  </link>
  <joint name="right_knee" type="revolute">
    <parent link="right_thigh"/>
    <child link="right_shank"/>
    <origin xyz="0.01 0 -0.42" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.4" upper="0.1" effort="300" velocity="10"/>
  </joint>
  <link name="right_shank">
    <inertial>
      <origin xyz="-0.012 -0.005 -0.18" rpy="0 0 0"/>
      <mass value="3.4240000000000004"/>
      <inertia ixx="0.045" ixy="0.0006" ixz="-0.002" iyy="0.044" iyz="0.0008" izz="0.006"/>
    </inertial>
  </link>
  <joint name="right_ankle_pitch" type="revolute">
    <parent link="right_shank"/>
    <child link="right_ankle"/>
    <origin xyz="-0.02 0 -0.41" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.9" upper="0.7" effort="300" velocity="10"/>
  </joint>
  <link name="right_ankle">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0004"/>
    </inertial>
  </link>
  <joint name="right_ankle_roll" type="revolute">
    <parent link="right_ankle"/>
    <child link="right_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" effort="300" velocity="10"/>
  </joint>
  <link name="right_foot">
    <inertial>
      <origin xyz="0.04 0 -0.05" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.002" ixy="0" ixz="0.0003" iyy="0.006" iyz="0" izz="0.007"/>
    </inertial>
    <collision>
      <origin xyz="0.045 0 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.24 0.10 0.03"/></geometry>
    </collision>
  </link>
  <joint name="waist_yaw" type="revolute">
    <parent link="pelvis"/>
    <child link="torso"/>
    <origin xyz="0 0 0.10" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" effort="300" velocity="10"/>
  </joint>
  <link name="torso">
    <inertial>
      <origin xyz="-0.015 0.004 0.24" rpy="0 0 0"/>
      <mass value="24.0"/>
      <inertia ixx="0.62" ixy="0.011" ixz="-0.024" iyy="0.55" iyz="0.008" izz="0.21"/>
    </inertial>
  </link>
  <joint name="head_fixed" type="fixed">
    <parent link="torso"/>
    <child link="head"/>
    <origin xyz="0.01 0 0.52" rpy="0 0 0"/>
  </joint>
  <link name="head">
    <inertial>
      <origin xyz="0.02 0 0.09" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.014" ixy="0" ixz="0.001" iyy="0.015" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <joint name="imu_fixed" type="fixed">
    <parent link="torso"/>
    <child link="imu"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
  </joint>
  <link name="imu">

  </link>
  <joint name="left_shoulder_roll" type="revolute">
    <parent link="torso"/>
    <child link="left_upper_arm"/>
    <origin xyz="0 0.19 0.42" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="300" velocity="10"/>
  </joint>
  <link name="left_upper_arm">
    <inertial>
      <origin xyz="0.01 0.02 -0.14" rpy="0 0 0"/>
      <mass value="2.1"/>
      <inertia ixx="0.016" ixy="0.0003" ixz="0.0008" iyy="0.017" iyz="-0.0004" izz="0.003"/>
    </inertial>
  </link>
  <joint name="left_shoulder_pitch" type="revolute">
    <parent link="left_upper_arm"/>
    <child link="left_forearm"/>
    <origin xyz="0 0 -0.28" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="300" velocity="10"/>
  </joint>
  <link name="left_forearm">
    <inertial>
      <origin xyz="0.02 0 -0.12" rpy="0 0 0"/>
      <mass value="1.4"/>
      <inertia ixx="0.009" ixy="0" ixz="0.0005" iyy="0.009" iyz="0" izz="0.002"/>
    </inertial>
  </link>
</robot>
