<?xml version="1.0"?>
<!--
  HOAP-3 humanoid (Fujitsu), the project's own model, written from the figures in the shared reference
  (hoap3.md: EPFL URDF, mc_rtc module and MATLAB models of the robot). Conventions: REP 103 (x forward, y left,
  z up); every joint frame is aligned with base_link when all joints are zero, which is the robot standing
  straight with the arms hanging down. Root link base_link is the pelvis, its origin on the waist pitch axis.

  Joints are declared in the project's canonical order (notes: l_hip_yaw ... head_roll); the kinematics crate
  keeps the declaration order as the order of the configuration vector.

  Limits: where the two sources differ, the column chosen is named at each joint. The rule is: keep q = 0
  (the standing pose every node starts from) inside the limits, otherwise prefer the tighter URDF column.
  Effort limits are sane values for the robot's DC servos with harmonic drives (legs and waist 4 N m, arms
  2 N m, head 1 N m, gripper 0.5 N m); every joint is limited to 5.8 rad/s.

  Masses follow the reference split (each leg 1.465 kg, each arm 0.857 kg, pelvis 0.417 kg, chest 3.26 kg,
  neck 0.071 kg, head 0.412 kg; total 8.804 kg); how a group's mass is spread over its links, the centres of
  mass and the inertias (solid boxes and cylinders of the link's shape) are this model's estimates.

  Geometry (metres): waist joint 0.125 below and 0.035 in front of the chest frame; hips 0.039 either side,
  0.055 below and 0.035 behind the waist joint, hip yaw/roll/pitch axes intersecting; thigh 0.105, shin 0.105,
  ankle pitch/roll axes intersecting, ankle axis to sole 0.040; sole centre 0.014 in front of and 0.005
  outside the ankle, which puts l_sole/r_sole at (-0.021, +-0.044, -0.305) from the waist joint at q = 0.
  Shoulders 0.111 either side of the chest frame, pitch/roll/yaw axes intersecting; upper arm 0.111. Forearm:
  the wrist joint is placed 0.133 below the elbow (the longer reading of the EPFL files), and the grasp point
  0.038 below the wrist, so that elbow to grasp is 0.171 as in the MATLAB model.
-->
<robot name="hoap3">
  <material name="grey"><color rgba="0.75 0.75 0.78 1"/></material>
  <material name="dark"><color rgba="0.25 0.25 0.28 1"/></material>

  <!-- Pelvis (waist), origin on the waist pitch axis. -->
  <link name="base_link">
    <inertial>
      <origin xyz="-0.03 0 -0.025" rpy="0 0 0"/>
      <mass value="0.417"/>
      <inertia ixx="5.8727e-04" ixy="0" ixz="0" iyy="3.0928e-04" iyz="0" izz="7.2280e-04"/>
    </inertial>
    <visual>
      <origin xyz="-0.035 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.08 0.12 0.05"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="-0.035 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.08 0.12 0.05"/></geometry>
    </collision>
  </link>
  <!-- Chest (body: onboard PC, batteries); the chest frame of the reference is at (-0.035, 0, 0.125) in this link. -->
  <link name="chest_link">
    <inertial>
      <origin xyz="-0.04 0 0.08" rpy="0 0 0"/>
      <mass value="3.26"/>
      <inertia ixx="1.3067e-02" ixy="0" ixz="0" iyy="8.8292e-03" iyz="0" izz="9.6713e-03"/>
    </inertial>
    <visual>
      <origin xyz="-0.035 0 0.085" rpy="0 0 0"/>
      <geometry><box size="0.1 0.16 0.15"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="-0.035 0 0.085" rpy="0 0 0"/>
      <geometry><box size="0.1 0.16 0.15"/></geometry>
    </collision>
  </link>

  <!-- ===================== left leg (1.465 kg) ===================== -->
  <!-- hip yaw: URDF column (-30..90 deg; MATLAB's is 1 deg wider), holds 0; positive turns the left toes outward. -->
  <joint name="l_hip_yaw" type="revolute">
    <parent link="base_link"/>
    <child link="l_hip_yaw_link"/>
    <origin xyz="-0.035 0.039 -0.055" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.523598776" upper="1.570796327" effort="4" velocity="5.8"/>
  </joint>
  <link name="l_hip_yaw_link">
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="7.8000e-06" ixy="0" ixz="0" iyy="7.8000e-06" iyz="0" izz="8.1000e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.03"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.03"/></geometry>
    </collision>
  </link>
  <!-- hip roll: URDF column (-20..30 deg), holds 0; positive rolls the left leg outward. -->
  <joint name="l_hip_roll" type="revolute">
    <parent link="l_hip_yaw_link"/>
    <child link="l_hip_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.349065850" upper="0.523598776" effort="4" velocity="5.8"/>
  </joint>
  <link name="l_hip_roll_link">
    <inertial>
      <origin xyz="0 0 -0.005" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="5.3333e-05" ixy="0" ixz="0" iyy="6.8333e-05" iyz="0" izz="6.8333e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.04 0.04"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.04 0.04"/></geometry>
    </collision>
  </link>
  <!-- hip pitch: URDF column (-80..70 deg), holds 0; negative swings the leg forward. -->
  <joint name="l_hip_pitch" type="revolute">
    <parent link="l_hip_roll_link"/>
    <child link="l_thigh_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.396263402" upper="1.221730476" effort="4" velocity="5.8"/>
  </joint>
  <link name="l_thigh_link">
    <inertial>
      <origin xyz="0 0 -0.045" rpy="0 0 0"/>
      <mass value="0.45"/>
      <inertia ixx="5.0719e-04" ixy="0" ixz="0" iyy="5.0719e-04" iyz="0" izz="1.8750e-04"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0525" rpy="0 0 0"/>
      <geometry><box size="0.05 0.05 0.105"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0525" rpy="0 0 0"/>
      <geometry><box size="0.05 0.05 0.105"/></geometry>
    </collision>
  </link>
  <!-- knee: MATLAB column (-1..130 deg), because the URDF's 5..130 excludes the straight leg q = 0; positive flexes. -->
  <joint name="l_knee" type="revolute">
    <parent link="l_thigh_link"/>
    <child link="l_shin_link"/>
    <origin xyz="0 0 -0.105" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.017453293" upper="2.268928028" effort="4" velocity="5.8"/>
  </joint>
  <link name="l_shin_link">
    <inertial>
      <origin xyz="0.003 0 -0.05" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="3.8062e-04" ixy="0" ixz="0" iyy="3.8062e-04" iyz="0" izz="1.1812e-04"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0525" rpy="0 0 0"/>
      <geometry><box size="0.045 0.045 0.105"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0525" rpy="0 0 0"/>
      <geometry><box size="0.045 0.045 0.105"/></geometry>
    </collision>
  </link>
  <!-- ankle pitch: URDF column (-60..60 deg; MATLAB -61..61). -->
  <joint name="l_ankle_pitch" type="revolute">
    <parent link="l_shin_link"/>
    <child link="l_ankle_pitch_link"/>
    <origin xyz="0 0 -0.105" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.047197551" upper="1.047197551" effort="4" velocity="5.8"/>
  </joint>
  <link name="l_ankle_pitch_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="2.0833e-05" ixy="0" ixz="0" iyy="2.0833e-05" iyz="0" izz="2.6667e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.03"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.03"/></geometry>
    </collision>
  </link>
  <!-- ankle roll: -25..25 deg, both sources agree. -->
  <joint name="l_ankle_roll" type="revolute">
    <parent link="l_ankle_pitch_link"/>
    <child link="l_foot_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.436332313" upper="0.436332313" effort="4" velocity="5.8"/>
  </joint>
  <!-- Foot: sole plate 0.108 x 0.073, x -0.040..+0.068 from the ankle axis, its bottom 0.040 below it. -->
  <link name="l_foot_link">
    <inertial>
      <origin xyz="0.01 0.005 -0.028" rpy="0 0 0"/>
      <mass value="0.315"/>
      <inertia ixx="1.5039e-04" ixy="0" ixz="0" iyy="3.1668e-04" iyz="0" izz="4.4607e-04"/>
    </inertial>
    <visual>
      <origin xyz="0.014 0.005 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.108 0.073 0.02"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0.014 0.005 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.108 0.073 0.02"/></geometry>
    </collision>
  </link>
  <!-- left sole centre, on the floor plane at q = 0. -->
  <link name="l_sole"/>
  <joint name="l_sole_joint" type="fixed">
    <parent link="l_foot_link"/>
    <child link="l_sole"/>
    <origin xyz="0.014 0.005 -0.04" rpy="0 0 0"/>
  </joint>

  <!-- ===================== right leg (1.465 kg) ===================== -->
  <!-- hip yaw: URDF column (-90..30 deg; MATLAB's is 1 deg wider), holds 0; negative turns the right toes outward. -->
  <joint name="r_hip_yaw" type="revolute">
    <parent link="base_link"/>
    <child link="r_hip_yaw_link"/>
    <origin xyz="-0.035 -0.039 -0.055" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.570796327" upper="0.523598776" effort="4" velocity="5.8"/>
  </joint>
  <link name="r_hip_yaw_link">
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="7.8000e-06" ixy="0" ixz="0" iyy="7.8000e-06" iyz="0" izz="8.1000e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.03"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.03"/></geometry>
    </collision>
  </link>
  <!-- hip roll: URDF column (-30..20 deg), holds 0; negative rolls the right leg outward. -->
  <joint name="r_hip_roll" type="revolute">
    <parent link="r_hip_yaw_link"/>
    <child link="r_hip_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.523598776" upper="0.349065850" effort="4" velocity="5.8"/>
  </joint>
  <link name="r_hip_roll_link">
    <inertial>
      <origin xyz="0 0 -0.005" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="5.3333e-05" ixy="0" ixz="0" iyy="6.8333e-05" iyz="0" izz="6.8333e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.04 0.04"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.04 0.04"/></geometry>
    </collision>
  </link>
  <!-- hip pitch: URDF column (-80..70 deg), holds 0; negative swings the leg forward. -->
  <joint name="r_hip_pitch" type="revolute">
    <parent link="r_hip_roll_link"/>
    <child link="r_thigh_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.396263402" upper="1.221730476" effort="4" velocity="5.8"/>
  </joint>
  <link name="r_thigh_link">
    <inertial>
      <origin xyz="0 0 -0.045" rpy="0 0 0"/>
      <mass value="0.45"/>
      <inertia ixx="5.0719e-04" ixy="0" ixz="0" iyy="5.0719e-04" iyz="0" izz="1.8750e-04"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0525" rpy="0 0 0"/>
      <geometry><box size="0.05 0.05 0.105"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0525" rpy="0 0 0"/>
      <geometry><box size="0.05 0.05 0.105"/></geometry>
    </collision>
  </link>
  <!-- knee: MATLAB column (-1..130 deg), because the URDF's 5..130 excludes the straight leg q = 0; positive flexes. -->
  <joint name="r_knee" type="revolute">
    <parent link="r_thigh_link"/>
    <child link="r_shin_link"/>
    <origin xyz="0 0 -0.105" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.017453293" upper="2.268928028" effort="4" velocity="5.8"/>
  </joint>
  <link name="r_shin_link">
    <inertial>
      <origin xyz="0.003 0 -0.05" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="3.8062e-04" ixy="0" ixz="0" iyy="3.8062e-04" iyz="0" izz="1.1812e-04"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0525" rpy="0 0 0"/>
      <geometry><box size="0.045 0.045 0.105"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0525" rpy="0 0 0"/>
      <geometry><box size="0.045 0.045 0.105"/></geometry>
    </collision>
  </link>
  <!-- ankle pitch: URDF column (-60..60 deg; MATLAB -61..61). -->
  <joint name="r_ankle_pitch" type="revolute">
    <parent link="r_shin_link"/>
    <child link="r_ankle_pitch_link"/>
    <origin xyz="0 0 -0.105" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.047197551" upper="1.047197551" effort="4" velocity="5.8"/>
  </joint>
  <link name="r_ankle_pitch_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="2.0833e-05" ixy="0" ixz="0" iyy="2.0833e-05" iyz="0" izz="2.6667e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.03"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.03"/></geometry>
    </collision>
  </link>
  <!-- ankle roll: -25..25 deg, both sources agree. -->
  <joint name="r_ankle_roll" type="revolute">
    <parent link="r_ankle_pitch_link"/>
    <child link="r_foot_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.436332313" upper="0.436332313" effort="4" velocity="5.8"/>
  </joint>
  <!-- Foot: sole plate 0.108 x 0.073, x -0.040..+0.068 from the ankle axis, its bottom 0.040 below it. -->
  <link name="r_foot_link">
    <inertial>
      <origin xyz="0.01 -0.005 -0.028" rpy="0 0 0"/>
      <mass value="0.315"/>
      <inertia ixx="1.5039e-04" ixy="0" ixz="0" iyy="3.1668e-04" iyz="0" izz="4.4607e-04"/>
    </inertial>
    <visual>
      <origin xyz="0.014 -0.005 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.108 0.073 0.02"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0.014 -0.005 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.108 0.073 0.02"/></geometry>
    </collision>
  </link>
  <!-- right sole centre, on the floor plane at q = 0. -->
  <link name="r_sole"/>
  <joint name="r_sole_joint" type="fixed">
    <parent link="r_foot_link"/>
    <child link="r_sole"/>
    <origin xyz="0.014 -0.005 -0.04" rpy="0 0 0"/>
  </joint>

  <!-- ===================== waist and head ===================== -->
  <!-- waist pitch: MATLAB column (-1..90 deg), because the URDF's 0..35 puts q = 0 on its edge; positive bends forward. -->
  <joint name="waist_pitch" type="revolute">
    <parent link="base_link"/>
    <child link="chest_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.017453293" upper="1.570796327" effort="4" velocity="5.8"/>
  </joint>

  <!-- ===================== left arm (0.857 kg) ===================== -->
  <!-- shoulder pitch: URDF column (-90..140 deg; MATLAB -91..151), holds 0; negative raises the arm forward. -->
  <joint name="l_shoulder_pitch" type="revolute">
    <parent link="chest_link"/>
    <child link="l_shoulder_pitch_link"/>
    <origin xyz="-0.035 0.111 0.125" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.570796327" upper="2.443460953" effort="2" velocity="5.8"/>
  </joint>
  <link name="l_shoulder_pitch_link">
    <inertial>
      <origin xyz="0 0.005 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="2.0833e-05" ixy="0" ixz="0" iyy="2.6667e-05" iyz="0" izz="2.0833e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0.005 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.03 0.04"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0.005 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.03 0.04"/></geometry>
    </collision>
  </link>
  <!-- shoulder roll: MATLAB column (-1..96 deg), because the URDF's 0..90 puts q = 0 on its edge; positive lifts the left arm sideways. -->
  <joint name="l_shoulder_roll" type="revolute">
    <parent link="l_shoulder_pitch_link"/>
    <child link="l_shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.017453293" upper="1.675516082" effort="2" velocity="5.8"/>
  </joint>
  <link name="l_shoulder_roll_link">
    <inertial>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="4.0000e-05" ixy="0" ixz="0" iyy="4.0000e-05" iyz="0" izz="4.0000e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.04"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.04"/></geometry>
    </collision>
  </link>
  <!-- shoulder yaw (humeral rotation): URDF column (-90..90 deg; MATLAB -91..91). -->
  <joint name="l_shoulder_yaw" type="revolute">
    <parent link="l_shoulder_roll_link"/>
    <child link="l_upper_arm_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.570796327" upper="1.570796327" effort="2" velocity="5.8"/>
  </joint>
  <link name="l_upper_arm_link">
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="2.9002e-04" ixy="0" ixz="0" iyy="2.9002e-04" iyz="0" izz="6.6667e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0555" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.111"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0555" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.111"/></geometry>
    </collision>
  </link>
  <!-- elbow: MATLAB column (-115..1 deg), because the URDF's -115..0 puts q = 0 on its edge; negative flexes (hand forward). -->
  <joint name="l_elbow" type="revolute">
    <parent link="l_upper_arm_link"/>
    <child link="l_forearm_link"/>
    <origin xyz="0 0 -0.111" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.007128640" upper="0.017453293" effort="2" velocity="5.8"/>
  </joint>
  <link name="l_forearm_link">
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="3.1523e-04" ixy="0" ixz="0" iyy="3.1523e-04" iyz="0" izz="4.0833e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0665" rpy="0 0 0"/>
      <geometry><box size="0.035 0.035 0.133"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0665" rpy="0 0 0"/>
      <geometry><box size="0.035 0.035 0.133"/></geometry>
    </collision>
  </link>
  <!-- wrist, about the forearm, 0.133 below the elbow: -60..60 deg (MATLAB, and the URDF's right wrist; the URDF's left -90..90 is not mirrored by its right, so both sides use -60..60). -->
  <joint name="l_wrist" type="revolute">
    <parent link="l_forearm_link"/>
    <child link="l_hand_link"/>
    <origin xyz="0 0 -0.133" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.047197551" upper="1.047197551" effort="2" velocity="5.8"/>
  </joint>
  <link name="l_hand_link">
    <inertial>
      <origin xyz="0 0 -0.018" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="2.9000e-05" ixy="0" ixz="0" iyy="4.1000e-05" iyz="0" izz="2.0000e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.04 0.02 0.05"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.04 0.02 0.05"/></geometry>
    </collision>
  </link>
  <!-- gripper finger (no figures in the sources): 0 = closed, positive swings the finger tip forward, away from the palm, up to 60 deg; -5 deg lets a grasp press past closed. -->
  <joint name="l_gripper" type="revolute">
    <parent link="l_hand_link"/>
    <child link="l_gripper_link"/>
    <origin xyz="0.015 0 -0.025" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.087266463" upper="1.047197551" effort="0.5" velocity="5.8"/>
  </joint>
  <link name="l_gripper_link">
    <inertial>
      <origin xyz="0 0 -0.015" rpy="0 0 0"/>
      <mass value="0.037"/>
      <inertia ixx="4.4708e-06" ixy="0" ixz="0" iyy="4.0854e-06" iyz="0" izz="1.0021e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0175" rpy="0 0 0"/>
      <geometry><box size="0.01 0.015 0.035"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0175" rpy="0 0 0"/>
      <geometry><box size="0.01 0.015 0.035"/></geometry>
    </collision>
  </link>
  <!-- left grasp point, 0.171 from the elbow (0.038 below the wrist joint). -->
  <link name="l_grasp"/>
  <joint name="l_grasp_joint" type="fixed">
    <parent link="l_hand_link"/>
    <child link="l_grasp"/>
    <origin xyz="0 0 -0.038" rpy="0 0 0"/>
  </joint>

  <!-- ===================== right arm (0.857 kg) ===================== -->
  <!-- shoulder pitch: URDF column (-90..140 deg; MATLAB -91..151), holds 0; negative raises the arm forward. -->
  <joint name="r_shoulder_pitch" type="revolute">
    <parent link="chest_link"/>
    <child link="r_shoulder_pitch_link"/>
    <origin xyz="-0.035 -0.111 0.125" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.570796327" upper="2.443460953" effort="2" velocity="5.8"/>
  </joint>
  <link name="r_shoulder_pitch_link">
    <inertial>
      <origin xyz="0 -0.005 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="2.0833e-05" ixy="0" ixz="0" iyy="2.6667e-05" iyz="0" izz="2.0833e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.005 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.03 0.04"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 -0.005 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.03 0.04"/></geometry>
    </collision>
  </link>
  <!-- shoulder roll: MATLAB column (-96..1 deg), because the URDF's -90..0 puts q = 0 on its edge; negative lifts the right arm sideways. -->
  <joint name="r_shoulder_roll" type="revolute">
    <parent link="r_shoulder_pitch_link"/>
    <child link="r_shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.675516082" upper="0.017453293" effort="2" velocity="5.8"/>
  </joint>
  <link name="r_shoulder_roll_link">
    <inertial>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="4.0000e-05" ixy="0" ixz="0" iyy="4.0000e-05" iyz="0" izz="4.0000e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.04"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.04"/></geometry>
    </collision>
  </link>
  <!-- shoulder yaw (humeral rotation): URDF column (-90..90 deg; MATLAB -91..91). -->
  <joint name="r_shoulder_yaw" type="revolute">
    <parent link="r_shoulder_roll_link"/>
    <child link="r_upper_arm_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.570796327" upper="1.570796327" effort="2" velocity="5.8"/>
  </joint>
  <link name="r_upper_arm_link">
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="2.9002e-04" ixy="0" ixz="0" iyy="2.9002e-04" iyz="0" izz="6.6667e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0555" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.111"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0555" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.111"/></geometry>
    </collision>
  </link>
  <!-- elbow: MATLAB column (-115..1 deg), because the URDF's -115..0 puts q = 0 on its edge; negative flexes (hand forward). -->
  <joint name="r_elbow" type="revolute">
    <parent link="r_upper_arm_link"/>
    <child link="r_forearm_link"/>
    <origin xyz="0 0 -0.111" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.007128640" upper="0.017453293" effort="2" velocity="5.8"/>
  </joint>
  <link name="r_forearm_link">
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="3.1523e-04" ixy="0" ixz="0" iyy="3.1523e-04" iyz="0" izz="4.0833e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0665" rpy="0 0 0"/>
      <geometry><box size="0.035 0.035 0.133"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0665" rpy="0 0 0"/>
      <geometry><box size="0.035 0.035 0.133"/></geometry>
    </collision>
  </link>
  <!-- wrist, about the forearm, 0.133 below the elbow: -60..60 deg (MATLAB, and the URDF's right wrist; the URDF's left -90..90 is not mirrored by its right, so both sides use -60..60). -->
  <joint name="r_wrist" type="revolute">
    <parent link="r_forearm_link"/>
    <child link="r_hand_link"/>
    <origin xyz="0 0 -0.133" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.047197551" upper="1.047197551" effort="2" velocity="5.8"/>
  </joint>
  <link name="r_hand_link">
    <inertial>
      <origin xyz="0 0 -0.018" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="2.9000e-05" ixy="0" ixz="0" iyy="4.1000e-05" iyz="0" izz="2.0000e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.04 0.02 0.05"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.04 0.02 0.05"/></geometry>
    </collision>
  </link>
  <!-- gripper finger (no figures in the sources): 0 = closed, positive swings the finger tip forward, away from the palm, up to 60 deg; -5 deg lets a grasp press past closed. -->
  <joint name="r_gripper" type="revolute">
    <parent link="r_hand_link"/>
    <child link="r_gripper_link"/>
    <origin xyz="0.015 0 -0.025" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.087266463" upper="1.047197551" effort="0.5" velocity="5.8"/>
  </joint>
  <link name="r_gripper_link">
    <inertial>
      <origin xyz="0 0 -0.015" rpy="0 0 0"/>
      <mass value="0.037"/>
      <inertia ixx="4.4708e-06" ixy="0" ixz="0" iyy="4.0854e-06" iyz="0" izz="1.0021e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0175" rpy="0 0 0"/>
      <geometry><box size="0.01 0.015 0.035"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0175" rpy="0 0 0"/>
      <geometry><box size="0.01 0.015 0.035"/></geometry>
    </collision>
  </link>
  <!-- right grasp point, 0.171 from the elbow (0.038 below the wrist joint). -->
  <link name="r_grasp"/>
  <joint name="r_grasp_joint" type="fixed">
    <parent link="r_hand_link"/>
    <child link="r_grasp"/>
    <origin xyz="0 0 -0.038" rpy="0 0 0"/>
  </joint>

  <!-- ===================== head (neck 0.071 kg, head 0.412 kg) ===================== -->
  <!-- head pan, 0.035 above the chest frame: -60..60 deg (URDF; the MATLAB model has no head). -->
  <joint name="head_pan" type="revolute">
    <parent link="chest_link"/>
    <child link="head_pan_link"/>
    <origin xyz="-0.035 0 0.16" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.047197551" upper="1.047197551" effort="1" velocity="5.8"/>
  </joint>
  <!-- Neck. -->
  <link name="head_pan_link">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="0.071"/>
      <inertia ixx="5.1919e-05" ixy="0" ixz="0" iyy="5.1919e-05" iyz="0" izz="7.9875e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.09"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.09"/></geometry>
    </collision>
  </link>
  <!-- head tilt, (0.015, 0, 0.103) from the pan axis: -45..15 deg (URDF); positive looks down. -->
  <joint name="head_tilt" type="revolute">
    <parent link="head_pan_link"/>
    <child link="head_tilt_link"/>
    <origin xyz="0.015 0 0.103" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.785398163" upper="0.261799388" effort="1" velocity="5.8"/>
  </joint>
  <!-- Tilt-to-roll bracket: 0.020 kg of the head's 0.412 kg, the rest is on head_link. -->
  <link name="head_tilt_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="2.1667e-06" ixy="0" ixz="0" iyy="1.3333e-06" iyz="0" izz="2.1667e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.03 0.02"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.03 0.02"/></geometry>
    </collision>
  </link>
  <!-- head roll, on the tilt axis: -15..15 deg (URDF). -->
  <joint name="head_roll" type="revolute">
    <parent link="head_tilt_link"/>
    <child link="head_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.261799388" upper="0.261799388" effort="1" velocity="5.8"/>
  </joint>
  <!-- Head with the stereo cameras. -->
  <link name="head_link">
    <inertial>
      <origin xyz="0.005 0 0" rpy="0 0 0"/>
      <mass value="0.392"/>
      <inertia ixx="4.8673e-04" ixy="0" ixz="0" iyy="4.2467e-04" iyz="0" izz="5.9127e-04"/>
    </inertial>
    <visual>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <geometry><box size="0.09 0.1 0.07"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <geometry><box size="0.09 0.1 0.07"/></geometry>
    </collision>
  </link>
  <!-- Head camera: x forward (REP 103 body convention, not the optical z-forward one). -->
  <link name="head_camera"/>
  <joint name="head_camera_joint" type="fixed">
    <parent link="head_link"/>
    <child link="head_camera"/>
    <origin xyz="0.055 0 0.01" rpy="0 0 0"/>
  </joint>

  <!-- IMU/accelerometer, on the waist: the reference gives (-0.0325, 0, 0.1095) from the waist frame; it is fixed to the pelvis (base_link), the body whose attitude it measures. -->
  <link name="imu_link"/>
  <joint name="imu_joint" type="fixed">
    <parent link="base_link"/>
    <child link="imu_link"/>
    <origin xyz="-0.0325 0 0.1095" rpy="0 0 0"/>
  </joint>
</robot>
