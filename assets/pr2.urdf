<?xml version="1.0"?>
<!--
  PR2 description for the multi-step manipulation planner (folding-chair task).

  What it is: the kinematic tree of the PR2 used by the planner, estimator and simulator:
  base_footprint -> base_link -> torso_lift_link (prismatic torso_lift_joint), the head
  (head_pan_joint, head_tilt_joint; the cameras sit on head_tilt_link), and both 7-DOF arms
  (r_ and l_) down to X_gripper_palm_link and X_gripper_tool_frame, with the gripper fingers.

  Where the numbers come from:
  * Every joint (type, parent, child, origin, axis, limit lower/upper/velocity/effort, mimic,
    safety_controller, calibration, dynamics) and every <inertial> block is copied verbatim from
    the public PR2 description (pr2_description, xacro-generated robots/pr2.urdf.xacro), stored in
    assets/reference/pr2_description.urdf (see /work/shared/reference/PR2_KINEMATICS.md).
    The tool-frame FK therefore equals the reference's.
  * The gripper: X_gripper_l_finger_joint is the one independent finger DOF (0 = closed,
    0.548 rad = fully open, about 0.09 m between the pads); X_gripper_r_finger_joint and both
    finger-tip joints are mimic joints of it, exactly as in the reference. The reference's gap
    joint (X_gripper_joint), the motor slider/screw joints, casters, lasers, sensor frames and
    the torso screw are left out.
  * Collision geometry: the reference uses meshes (not shipped). Here every link that can touch
    something has PRIMITIVE shapes (box, cylinder, sphere) sized from the real PR2 and kept a few
    millimetres inside the real volume, so that: with torso and all arm joints at zero the robot is
    free of self-collision except between links adjacent in the tree; the palm clears the forearm
    over the whole wrist_flex range; the upper arm clears the shoulder drum at full shoulder lift.
    The base_link's rear box is the reference's own base_bellow_link primitive.
    URDF cylinders lie along their local z; arm cylinders are turned onto the link's x axis with
    rpy = (0, pi/2, 0), flex-axis housings onto y with rpy = (pi/2, 0, 0).
  * <visual> elements equal the collision primitives (for drawing).
  * r_gripper_r_finger_link / X_r_finger_tip_link frames are not flipped (the reference flips only
    their meshes by rpy = pi 0 0), so their boxes are the y-mirror of the l_ finger boxes.
  When editing the geometry, re-check self-collision at the zero posture, the rest postures of
  assets/scene.toml and the wrist_flex range.
-->
<robot name="pr2">
  <material name="White">
    <color rgba="1 1 1 1"/>
  </material>
  <material name="Grey">
    <color rgba="0.7 0.7 0.7 1"/>
  </material>
  <material name="Blue">
    <color rgba="0.2 0.3 0.8 1"/>
  </material>
  <material name="Green">
    <color rgba="0.1 0.6 0.2 1"/>
  </material>
  <link name="base_footprint">
    <inertial>
      <mass value="1.0" />
      <origin xyz="0 0 0" />
      <inertia ixx="0.01" ixy="0.0" ixz="0.0" iyy="0.01" iyz="0.0" izz="0.01" />
    </inertial>
  </link>
  <joint name="base_footprint_joint" type="fixed">
    <parent link="base_footprint" />
    <child link="base_link" />
    <origin rpy="0 0 0" xyz="0 0 0.051" />
  </joint>
  <link name="base_link">
    <inertial>
      <mass value="116.0" />
      <origin xyz="-0.061 0.0 0.1465" />
      <inertia ixx="5.652232699207" ixy="-0.009719934438" ixz="1.293988226423" iyy="5.669473158652" iyz="-0.007379583694" izz="3.683196351726" />
    </inertial>
    <!-- mobile base: 0.66 x 0.66 footprint, floor+0.03 .. floor+0.30 (base_link is 0.051 above the floor) -->
    <visual>
      <origin xyz="0 0 0.114" rpy="0 0 0"/>
      <geometry>
        <box size="0.66 0.66 0.27"/>
      </geometry>
      <material name="White"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.114" rpy="0 0 0"/>
      <geometry>
        <box size="0.66 0.66 0.27"/>
      </geometry>
    </collision>
    <!-- fixed rear spine cover: the reference base_bellow_link box (0.05 x 0.37 x 0.3 at -0.29 0 0.8) -->
    <visual>
      <origin xyz="-0.29 0 0.8" rpy="0 0 0"/>
      <geometry>
        <box size="0.05 0.37 0.3"/>
      </geometry>
      <material name="White"/>
    </visual>
    <collision>
      <origin xyz="-0.29 0 0.8" rpy="0 0 0"/>
      <geometry>
        <box size="0.05 0.37 0.3"/>
      </geometry>
    </collision>
  </link>
  <joint name="torso_lift_joint" type="prismatic">
    <parent link="base_link" />
    <child link="torso_lift_link" />
    <origin rpy="0 0 0" xyz="-0.05 0 0.739675" />
    <axis xyz="0 0 1" />
    <limit effort="10000" lower="0.0" upper="0.33" velocity="0.013" />
    <safety_controller k_position="100" k_velocity="2000000" soft_lower_limit="0.0115" soft_upper_limit="0.325" />
    <calibration falling="0.00475" />
    <dynamics damping="20000.0" />
  </joint>
  <link name="torso_lift_link">
    <inertial>
      <mass value="36.248046" />
      <origin xyz="-0.1 0 -0.0885" />
      <inertia ixx="2.771653750257" ixy="0.004284522609" ixz="-0.160418504506" iyy="2.510019507959" iyz="0.029664468704" izz="0.526432355569" />
    </inertial>
    <!-- torso column behind the shoulder pan axes: x -0.21..-0.05, y +-0.17, z -0.59..0.26 -->
    <visual>
      <origin xyz="-0.13 0 -0.165" rpy="0 0 0"/>
      <geometry>
        <box size="0.16 0.34 0.85"/>
      </geometry>
      <material name="White"/>
    </visual>
    <collision>
      <origin xyz="-0.13 0 -0.165" rpy="0 0 0"/>
      <geometry>
        <box size="0.16 0.34 0.85"/>
      </geometry>
    </collision>
  </link>
  <joint name="head_pan_joint" type="revolute">
    <parent link="torso_lift_link" />
    <child link="head_pan_link" />
    <origin rpy="0.0 0.0 0.0" xyz="-0.01707 0.0 0.38145" />
    <axis xyz="0 0 1" />
    <limit effort="2.645" lower="-3.007" upper="3.007" velocity="6" />
    <safety_controller k_position="100" k_velocity="1.5" soft_lower_limit="-2.857" soft_upper_limit="2.857" />
    <calibration rising="0.0" />
    <dynamics damping="0.5" />
  </joint>
  <link name="head_pan_link">
    <inertial>
      <mass value="6.339" />
      <origin rpy="0 0 0" xyz="0.010907 0.031693 0.090507" />
      <inertia ixx="0.032497592" ixy="0.00063604088" ixz="0.0025851534" iyy="0.046545627" iyz="-0.0024534295" izz="0.057652724" />
    </inertial>
    <!-- neck / pan turntable -->
    <visual>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.12 0.14 0.06"/>
      </geometry>
      <material name="Blue"/>
    </visual>
    <collision>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.12 0.14 0.06"/>
      </geometry>
    </collision>
  </link>
  <joint name="head_tilt_joint" type="revolute">
    <parent link="head_pan_link" />
    <child link="head_tilt_link" />
    <origin rpy="0 0 0" xyz="0.068 0 0" />
    <axis xyz="0 1 0" />
    <limit effort="18" lower="-0.471238" upper="1.39626" velocity="5" />
    <safety_controller k_position="100" k_velocity="3.0" soft_lower_limit="-0.3712" soft_upper_limit="1.29626" />
    <calibration falling="0.0" />
    <dynamics damping="10.0" />
  </joint>
  <link name="head_tilt_link">
    <inertial>
      <mass value="4.479" />
      <origin rpy="0 0 0" xyz="0.001716 -0.019556 0.055002" />
      <inertia ixx="0.024223222" ixy="0.00062063507" ixz="-0.000096909696" iyy="0.054723086" iyz="0.00279702400" izz="0.067306377" />
    </inertial>
    <!-- sensor head (stereo pair and camera housing) -->
    <visual>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry>
        <box size="0.12 0.24 0.1"/>
      </geometry>
      <material name="Blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry>
        <box size="0.12 0.24 0.1"/>
      </geometry>
    </collision>
  </link>
  <joint name="r_shoulder_pan_joint" type="revolute">
    <parent link="torso_lift_link" />
    <child link="r_shoulder_pan_link" />
    <origin rpy="0 0 0" xyz="0.0 -0.188 0.0" />
    <axis xyz="0 0 1" />
    <limit effort="30" lower="-2.2853981634" upper="0.714601836603" velocity="2.088" />
    <safety_controller k_position="100" k_velocity="10" soft_lower_limit="-2.1353981634" soft_upper_limit="0.564601836603" />
    <calibration rising="-0.785398163397" />
    <dynamics damping="10.0" />
  </joint>
  <link name="r_shoulder_pan_link">
    <inertial>
      <mass value="25.799322" />
      <origin rpy="0 0 0" xyz="-0.001201 0.024513 -0.098231" />
      <inertia ixx="0.866179142480" ixy="-0.06086507933" ixz="-0.12118061183" iyy="0.87421714893" iyz="-0.05886609911" izz="0.27353821674" />
    </inertial>
    <!-- shoulder drum about the pan axis, z -0.24..0.08 -->
    <visual>
      <origin xyz="-0.015 0 -0.08" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.07" length="0.32"/>
      </geometry>
      <material name="White"/>
    </visual>
    <collision>
      <origin xyz="-0.015 0 -0.08" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.07" length="0.32"/>
      </geometry>
    </collision>
  </link>
  <joint name="r_shoulder_lift_joint" type="revolute">
    <parent link="r_shoulder_pan_link" />
    <child link="r_shoulder_lift_link" />
    <origin rpy="0 0 0" xyz="0.1 0 0" />
    <axis xyz="0 1 0" />
    <limit effort="30" lower="-0.5236" upper="1.3963" velocity="2.082" />
    <safety_controller k_position="100" k_velocity="10" soft_lower_limit="-0.3536" soft_upper_limit="1.2963" />
    <calibration falling="0.0" />
    <dynamics damping="10.0" />
  </joint>
  <link name="r_shoulder_lift_link">
    <inertial>
      <mass value="2.74988" />
      <origin rpy="0 0 0" xyz="0.02195 -0.02664 -0.03127" />
      <inertia ixx="0.02105584615" ixy="0.00496704022" ixz="-0.00194808955" iyy="0.02127223737" iyz="0.00110425490" izz="0.01975753814" />
    </inertial>
    <!-- shoulder lift actuator around the lift axis -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
      <material name="White"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
    </collision>
  </link>
  <joint name="r_upper_arm_roll_joint" type="revolute">
    <parent link="r_shoulder_lift_link" />
    <child link="r_upper_arm_roll_link" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="1 0 0" />
    <limit effort="30" lower="-3.9" upper="0.8" velocity="3.27" />
    <safety_controller k_position="100" k_velocity="2" soft_lower_limit="-3.75" soft_upper_limit="0.65" />
    <calibration rising="-1.57079632679" />
    <dynamics damping="0.1" />
  </joint>
  <link name="r_upper_arm_roll_link">
    <inertial>
      <mass value="0.1" />
      <origin rpy="0 0 0" xyz="0.0 0 0" />
      <inertia ixx="0.01" ixy="0.00" ixz="0.00" iyy="0.01" iyz="0.00" izz="0.01" />
    </inertial>
  </link>
  <joint name="r_upper_arm_joint" type="fixed">
    <parent link="r_upper_arm_roll_link" />
    <child link="r_upper_arm_link" />
    <origin rpy="0 0 0" xyz="0 0 0" />
  </joint>
  <link name="r_upper_arm_link">
    <inertial>
      <mass value="6.01769" />
      <origin xyz="0.21398 -0.01621 -0.0002" />
      <inertia ixx="0.01537748957" ixy="0.00375711247" ixz="-0.00070852914" iyy="0.0747367044" iyz="-0.0001793645" izz="0.07608763307" />
    </inertial>
    <!-- upper arm body, x 0.09..0.28, then the narrower elbow end x 0.28..0.345 (elbow axis at x = 0.4) -->
    <visual>
      <origin xyz="0.185 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.055" length="0.19"/>
      </geometry>
      <material name="White"/>
    </visual>
    <collision>
      <origin xyz="0.185 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.055" length="0.19"/>
      </geometry>
    </collision>
    <visual>
      <origin xyz="0.3125 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.035" length="0.065"/>
      </geometry>
      <material name="White"/>
    </visual>
    <collision>
      <origin xyz="0.3125 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.035" length="0.065"/>
      </geometry>
    </collision>
  </link>
  <joint name="r_elbow_flex_joint" type="revolute">
    <parent link="r_upper_arm_link" />
    <child link="r_elbow_flex_link" />
    <origin rpy="0 0 0" xyz="0.4 0 0" />
    <axis xyz="0 1 0" />
    <limit effort="30" lower="-2.3213" upper="0.00" velocity="3.3" />
    <safety_controller k_position="100" k_velocity="3" soft_lower_limit="-2.1213" soft_upper_limit="-0.15" />
    <calibration falling="-1.1606" />
    <dynamics damping="1.0" />
  </joint>
  <link name="r_elbow_flex_link">
    <inertial>
      <mass value="1.90327" />
      <origin xyz="0.01014 0.00032 -0.01211" />
      <inertia ixx="0.00346541989" ixy="0.00004066825" ixz="0.00043171614" iyy="0.00441606455" iyz="-0.00003968914" izz="0.00359156824" />
    </inertial>
    <!-- elbow housing, along the flex axis -->
    <visual>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.05" length="0.09"/>
      </geometry>
      <material name="White"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.05" length="0.09"/>
      </geometry>
    </collision>
  </link>
  <joint name="r_forearm_roll_joint" type="continuous">
    <parent link="r_elbow_flex_link" />
    <child link="r_forearm_roll_link" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="1 0 0" />
    <limit effort="30" velocity="3.6" />
    <safety_controller k_velocity="1" />
    <calibration rising="0.0" />
    <dynamics damping="0.1" />
  </joint>
  <link name="r_forearm_roll_link">
    <inertial>
      <mass value="0.1" />
      <origin xyz="0 0 0" />
      <inertia ixx="0.01" ixy="0.00" ixz="0.00" iyy="0.01" iyz="0.00" izz="0.01" />
    </inertial>
  </link>
  <joint name="r_forearm_joint" type="fixed">
    <parent link="r_forearm_roll_link" />
    <child link="r_forearm_link" />
    <origin rpy="0 0 0" xyz="0 0 0" />
  </joint>
  <link name="r_forearm_link">
    <inertial>
      <mass value="2.57968" />
      <origin xyz="0.18791 -0.00017 -0.00912" />
      <inertia ixx="0.00364857222" ixy="0.00005215877" ixz="0.00071534842" iyy="0.01507736897" iyz="-0.00001310770" izz="0.01659310749" />
    </inertial>
    <!-- forearm body, x 0.08..0.25 (wrist axis at x = 0.321) -->
    <visual>
      <origin xyz="0.165 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.17"/>
      </geometry>
      <material name="Grey"/>
    </visual>
    <collision>
      <origin xyz="0.165 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.17"/>
      </geometry>
    </collision>
  </link>
  <joint name="r_wrist_flex_joint" type="revolute">
    <parent link="r_forearm_link" />
    <child link="r_wrist_flex_link" />
    <origin rpy="0 0 0" xyz="0.321 0 0" />
    <axis xyz="0 1 0" />
    <limit effort="10" lower="-2.18" upper="0.0" velocity="3.078" />
    <safety_controller k_position="20" k_velocity="4" soft_lower_limit="-2.0" soft_upper_limit="-0.1" />
    <calibration falling="-0.5410521" />
    <dynamics damping="0.1" />
  </joint>
  <link name="r_wrist_flex_link">
    <inertial>
      <mass value="0.61402" />
      <origin xyz="-0.00157 0.0 -0.00075" />
      <inertia ixx="0.00065165722" ixy="0.00000028864" ixz="0.00000303477" iyy="0.00019824443" iyz="-0.00000022645" izz="0.00064450498" />
    </inertial>
    <!-- wrist flex joint housing, along the flex axis -->
    <visual>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.06"/>
      </geometry>
      <material name="Grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.06"/>
      </geometry>
    </collision>
  </link>
  <joint name="r_wrist_roll_joint" type="continuous">
    <parent link="r_wrist_flex_link" />
    <child link="r_wrist_roll_link" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="1 0 0" />
    <limit effort="10" velocity="3.6" />
    <safety_controller k_velocity="2" />
    <calibration rising="-1.57079632679" />
    <dynamics damping="0.1" />
  </joint>
  <link name="r_wrist_roll_link">
    <inertial>
      <mass value="0.1" />
      <origin xyz="0 0 0" />
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01" />
    </inertial>
    <!-- wrist roll flange, x 0..0.03 -->
    <visual>
      <origin xyz="0.015 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.03"/>
      </geometry>
      <material name="Grey"/>
    </visual>
    <collision>
      <origin xyz="0.015 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.03"/>
      </geometry>
    </collision>
  </link>
  <joint name="r_gripper_palm_joint" type="fixed">
    <parent link="r_wrist_roll_link" />
    <child link="r_gripper_palm_link" />
    <origin rpy="0 0 0" xyz="0 0 0" />
  </joint>
  <link name="r_gripper_palm_link">
    <inertial>
      <mass value="0.58007" />
      <origin rpy="0 0 0" xyz="0.06623 0.00053 -0.00119" />
      <inertia ixx="0.00035223921" ixy="-0.00001580476" ixz="-0.00000091750" iyy="0.00067741312" iyz="-0.00000059554" izz="0.00086563316" />
    </inertial>
    <!-- palm, x 0.035..0.115 (finger pivots at x = 0.07691) -->
    <visual>
      <origin xyz="0.075 0 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.08 0.07 0.05"/>
      </geometry>
      <material name="Grey"/>
    </visual>
    <collision>
      <origin xyz="0.075 0 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.08 0.07 0.05"/>
      </geometry>
    </collision>
  </link>
  <joint name="r_gripper_tool_joint" type="fixed">
    <parent link="r_gripper_palm_link" />
    <child link="r_gripper_tool_frame" />
    <origin rpy="0 0 0" xyz="0.18 0 0" />
  </joint>
  <link name="r_gripper_tool_frame">
  </link>
  <joint name="r_gripper_l_finger_joint" type="revolute">
    <parent link="r_gripper_palm_link" />
    <child link="r_gripper_l_finger_link" />
    <origin rpy="0 0 0" xyz="0.07691 0.01 0" />
    <axis xyz="0 0 1" />
    <limit effort="1000.0" lower="0.0" upper="0.548" velocity="0.5" />
    <dynamics damping="0.02" />
  </joint>
  <link name="r_gripper_l_finger_link">
    <inertial>
      <mass value="0.17126" />
      <origin rpy="0 0 0" xyz="0.03598 0.01730 -0.00164" />
      <inertia ixx="0.00007756198" ixy="0.00000149095" ixz="-0.00000983385" iyy="0.00019708305" iyz="-0.00000306125" izz="0.00018105446" />
    </inertial>
    <!-- proximal finger, x 0.008..0.083 -->
    <visual>
      <origin xyz="0.0455 0.004 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.075 0.014 0.024"/>
      </geometry>
      <material name="Green"/>
    </visual>
    <collision>
      <origin xyz="0.0455 0.004 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.075 0.014 0.024"/>
      </geometry>
    </collision>
  </link>
  <joint name="r_gripper_r_finger_joint" type="revolute">
    <parent link="r_gripper_palm_link" />
    <child link="r_gripper_r_finger_link" />
    <origin rpy="0 0 0" xyz="0.07691 -0.01 0" />
    <axis xyz="0 0 -1" />
    <limit effort="1000.0" lower="0.0" upper="0.548" velocity="0.5" />
    <mimic joint="r_gripper_l_finger_joint" multiplier="1" offset="0" />
    <dynamics damping="0.02" />
  </joint>
  <link name="r_gripper_r_finger_link">
    <inertial>
      <mass value="0.17389" />
      <origin rpy="0 0 0" xyz="0.03576 -0.01736 -0.00095" />
      <inertia ixx="0.00007738410" ixy="-0.00000209309" ixz="-0.00000836228" iyy="0.00019847383" iyz="0.00000246110" izz="0.00018106988" />
    </inertial>
    <!-- proximal finger (mirror of l_finger) -->
    <visual>
      <origin xyz="0.0455 -0.004 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.075 0.014 0.024"/>
      </geometry>
      <material name="Green"/>
    </visual>
    <collision>
      <origin xyz="0.0455 -0.004 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.075 0.014 0.024"/>
      </geometry>
    </collision>
  </link>
  <joint name="r_gripper_l_finger_tip_joint" type="revolute">
    <parent link="r_gripper_l_finger_link" />
    <child link="r_gripper_l_finger_tip_link" />
    <origin rpy="0 0 0" xyz="0.09137 0.00495 0" />
    <axis xyz="0 0 -1" />
    <limit effort="1000.0" lower="0.0" upper="0.548" velocity="0.5" />
    <mimic joint="r_gripper_l_finger_joint" multiplier="1" offset="0" />
    <dynamics damping="0.001" />
  </joint>
  <link name="r_gripper_l_finger_tip_link">
    <inertial>
      <mass value="0.04419" />
      <origin rpy="0 0 0" xyz="0.00423 0.00284 0.0" />
      <inertia ixx="0.00000837047" ixy="0.00000583632" ixz="0.0" iyy="0.00000987067" iyz="0.0" izz="0.00001541768" />
    </inertial>
    <!-- finger tip pad; inner face 1.5 mm short of the centre line when closed -->
    <visual>
      <origin xyz="0.021 -0.00575 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.038 0.0155 0.02"/>
      </geometry>
      <material name="Green"/>
    </visual>
    <collision>
      <origin xyz="0.021 -0.00575 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.038 0.0155 0.02"/>
      </geometry>
    </collision>
  </link>
  <joint name="r_gripper_r_finger_tip_joint" type="revolute">
    <parent link="r_gripper_r_finger_link" />
    <child link="r_gripper_r_finger_tip_link" />
    <origin rpy="0 0 0" xyz="0.09137 -0.00495 0" />
    <axis xyz="0 0 1" />
    <limit effort="1000.0" lower="0.0" upper="0.548" velocity="0.5" />
    <mimic joint="r_gripper_l_finger_joint" multiplier="1" offset="0" />
    <dynamics damping="0.001" />
  </joint>
  <link name="r_gripper_r_finger_tip_link">
    <inertial>
      <mass value="0.04419" />
      <origin rpy="0 0 0" xyz="0.00423 -0.00284 0.0" />
      <inertia ixx="0.00000837047" ixy="-0.00000583632" ixz="0.0" iyy="0.00000987067" iyz="0.0" izz="0.00001541768" />
    </inertial>
    <!-- finger tip pad (mirror of l_finger_tip) -->
    <visual>
      <origin xyz="0.021 0.00575 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.038 0.0155 0.02"/>
      </geometry>
      <material name="Green"/>
    </visual>
    <collision>
      <origin xyz="0.021 0.00575 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.038 0.0155 0.02"/>
      </geometry>
    </collision>
  </link>
  <joint name="l_shoulder_pan_joint" type="revolute">
    <parent link="torso_lift_link" />
    <child link="l_shoulder_pan_link" />
    <origin rpy="0 0 0" xyz="0.0 0.188 0.0" />
    <axis xyz="0 0 1" />
    <limit effort="30" lower="-0.714601836603" upper="2.2853981634" velocity="2.088" />
    <safety_controller k_position="100" k_velocity="10" soft_lower_limit="-0.564601836603" soft_upper_limit="2.1353981634" />
    <calibration rising="0.785398163397" />
    <dynamics damping="10.0" />
  </joint>
  <link name="l_shoulder_pan_link">
    <inertial>
      <mass value="25.799322" />
      <origin rpy="0 0 0" xyz="-0.001201 0.024513 -0.098231" />
      <inertia ixx="0.866179142480" ixy="-0.06086507933" ixz="-0.12118061183" iyy="0.87421714893" iyz="-0.05886609911" izz="0.27353821674" />
    </inertial>
    <!-- shoulder drum about the pan axis, z -0.24..0.08 -->
    <visual>
      <origin xyz="-0.015 0 -0.08" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.07" length="0.32"/>
      </geometry>
      <material name="White"/>
    </visual>
    <collision>
      <origin xyz="-0.015 0 -0.08" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.07" length="0.32"/>
      </geometry>
    </collision>
  </link>
  <joint name="l_shoulder_lift_joint" type="revolute">
    <parent link="l_shoulder_pan_link" />
    <child link="l_shoulder_lift_link" />
    <origin rpy="0 0 0" xyz="0.1 0 0" />
    <axis xyz="0 1 0" />
    <limit effort="30" lower="-0.5236" upper="1.3963" velocity="2.082" />
    <safety_controller k_position="100" k_velocity="10" soft_lower_limit="-0.3536" soft_upper_limit="1.2963" />
    <calibration falling="0.0" />
    <dynamics damping="10.0" />
  </joint>
  <link name="l_shoulder_lift_link">
    <inertial>
      <mass value="2.74988" />
      <origin rpy="0 0 0" xyz="0.02195 -0.02664 -0.03127" />
      <inertia ixx="0.02105584615" ixy="0.00496704022" ixz="-0.00194808955" iyy="0.02127223737" iyz="0.00110425490" izz="0.01975753814" />
    </inertial>
    <!-- shoulder lift actuator around the lift axis -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
      <material name="White"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
    </collision>
  </link>
  <joint name="l_upper_arm_roll_joint" type="revolute">
    <parent link="l_shoulder_lift_link" />
    <child link="l_upper_arm_roll_link" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="1 0 0" />
    <limit effort="30" lower="-0.8" upper="3.9" velocity="3.27" />
    <safety_controller k_position="100" k_velocity="2" soft_lower_limit="-0.65" soft_upper_limit="3.75" />
    <calibration rising="1.57079632679" />
    <dynamics damping="0.1" />
  </joint>
  <link name="l_upper_arm_roll_link">
    <inertial>
      <mass value="0.1" />
      <origin rpy="0 0 0" xyz="0.0 0 0" />
      <inertia ixx="0.01" ixy="0.00" ixz="0.00" iyy="0.01" iyz="0.00" izz="0.01" />
    </inertial>
  </link>
  <joint name="l_upper_arm_joint" type="fixed">
    <parent link="l_upper_arm_roll_link" />
    <child link="l_upper_arm_link" />
    <origin rpy="0 0 0" xyz="0 0 0" />
  </joint>
  <link name="l_upper_arm_link">
    <inertial>
      <mass value="6.01769" />
      <origin xyz="0.21405 0.01658 -0.00057" />
      <inertia ixx="0.01530603856" ixy="-0.00339324862" ixz="0.00060765455" iyy="0.07473694455" iyz="-0.00019953729" izz="0.07601594191" />
    </inertial>
    <!-- upper arm body, x 0.09..0.28, then the narrower elbow end x 0.28..0.345 (elbow axis at x = 0.4) -->
    <visual>
      <origin xyz="0.185 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.055" length="0.19"/>
      </geometry>
      <material name="White"/>
    </visual>
    <collision>
      <origin xyz="0.185 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.055" length="0.19"/>
      </geometry>
    </collision>
    <visual>
      <origin xyz="0.3125 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.035" length="0.065"/>
      </geometry>
      <material name="White"/>
    </visual>
    <collision>
      <origin xyz="0.3125 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.035" length="0.065"/>
      </geometry>
    </collision>
  </link>
  <joint name="l_elbow_flex_joint" type="revolute">
    <parent link="l_upper_arm_link" />
    <child link="l_elbow_flex_link" />
    <origin rpy="0 0 0" xyz="0.4 0 0" />
    <axis xyz="0 1 0" />
    <limit effort="30" lower="-2.3213" upper="0.00" velocity="3.3" />
    <safety_controller k_position="100" k_velocity="3" soft_lower_limit="-2.1213" soft_upper_limit="-0.15" />
    <calibration falling="-1.1606" />
    <dynamics damping="1.0" />
  </joint>
  <link name="l_elbow_flex_link">
    <inertial>
      <mass value="1.90327" />
      <origin xyz="0.01014 0.00032 -0.01211" />
      <inertia ixx="0.00346541989" ixy="0.00004066825" ixz="0.00043171614" iyy="0.00441606455" iyz="-0.00003968914" izz="0.00359156824" />
    </inertial>
    <!-- elbow housing, along the flex axis -->
    <visual>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.05" length="0.09"/>
      </geometry>
      <material name="White"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.05" length="0.09"/>
      </geometry>
    </collision>
  </link>
  <joint name="l_forearm_roll_joint" type="continuous">
    <parent link="l_elbow_flex_link" />
    <child link="l_forearm_roll_link" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="1 0 0" />
    <limit effort="30" velocity="3.6" />
    <safety_controller k_velocity="1" />
    <calibration rising="0.0" />
    <dynamics damping="0.1" />
  </joint>
  <link name="l_forearm_roll_link">
    <inertial>
      <mass value="0.1" />
      <origin xyz="0 0 0" />
      <inertia ixx="0.01" ixy="0.00" ixz="0.00" iyy="0.01" iyz="0.00" izz="0.01" />
    </inertial>
  </link>
  <joint name="l_forearm_joint" type="fixed">
    <parent link="l_forearm_roll_link" />
    <child link="l_forearm_link" />
    <origin rpy="0 0 0" xyz="0 0 0" />
  </joint>
  <link name="l_forearm_link">
    <inertial>
      <mass value="2.57968" />
      <origin xyz="0.18791 -0.00017 -0.00912" />
      <inertia ixx="0.00364857222" ixy="0.00005215877" ixz="0.00071534842" iyy="0.01507736897" iyz="-0.00001310770" izz="0.01659310749" />
    </inertial>
    <!-- forearm body, x 0.08..0.25 (wrist axis at x = 0.321) -->
    <visual>
      <origin xyz="0.165 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.17"/>
      </geometry>
      <material name="Grey"/>
    </visual>
    <collision>
      <origin xyz="0.165 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.17"/>
      </geometry>
    </collision>
  </link>
  <joint name="l_wrist_flex_joint" type="revolute">
    <parent link="l_forearm_link" />
    <child link="l_wrist_flex_link" />
    <origin rpy="0 0 0" xyz="0.321 0 0" />
    <axis xyz="0 1 0" />
    <limit effort="10" lower="-2.18" upper="0.0" velocity="3.078" />
    <safety_controller k_position="20" k_velocity="4" soft_lower_limit="-2.0" soft_upper_limit="-0.1" />
    <calibration falling="-0.5410521" />
    <dynamics damping="0.1" />
  </joint>
  <link name="l_wrist_flex_link">
    <inertial>
      <mass value="0.61402" />
      <origin xyz="-0.00157 0.0 -0.00075" />
      <inertia ixx="0.00065165722" ixy="0.00000028864" ixz="0.00000303477" iyy="0.00019824443" iyz="-0.00000022645" izz="0.00064450498" />
    </inertial>
    <!-- wrist flex joint housing, along the flex axis -->
    <visual>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.06"/>
      </geometry>
      <material name="Grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.06"/>
      </geometry>
    </collision>
  </link>
  <joint name="l_wrist_roll_joint" type="continuous">
    <parent link="l_wrist_flex_link" />
    <child link="l_wrist_roll_link" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="1 0 0" />
    <limit effort="10" velocity="3.6" />
    <safety_controller k_velocity="2" />
    <calibration rising="-1.57079632679" />
    <dynamics damping="0.1" />
  </joint>
  <link name="l_wrist_roll_link">
    <inertial>
      <mass value="0.1" />
      <origin xyz="0 0 0" />
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01" />
    </inertial>
    <!-- wrist roll flange, x 0..0.03 -->
    <visual>
      <origin xyz="0.015 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.03"/>
      </geometry>
      <material name="Grey"/>
    </visual>
    <collision>
      <origin xyz="0.015 0 0" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.03"/>
      </geometry>
    </collision>
  </link>
  <joint name="l_gripper_palm_joint" type="fixed">
    <parent link="l_wrist_roll_link" />
    <child link="l_gripper_palm_link" />
    <origin rpy="0 0 0" xyz="0 0 0" />
  </joint>
  <link name="l_gripper_palm_link">
    <inertial>
      <mass value="0.58007" />
      <origin rpy="0 0 0" xyz="0.06623 0.00053 -0.00119" />
      <inertia ixx="0.00035223921" ixy="-0.00001580476" ixz="-0.00000091750" iyy="0.00067741312" iyz="-0.00000059554" izz="0.00086563316" />
    </inertial>
    <!-- palm, x 0.035..0.115 (finger pivots at x = 0.07691) -->
    <visual>
      <origin xyz="0.075 0 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.08 0.07 0.05"/>
      </geometry>
      <material name="Grey"/>
    </visual>
    <collision>
      <origin xyz="0.075 0 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.08 0.07 0.05"/>
      </geometry>
    </collision>
  </link>
  <joint name="l_gripper_tool_joint" type="fixed">
    <parent link="l_gripper_palm_link" />
    <child link="l_gripper_tool_frame" />
    <origin rpy="0 0 0" xyz="0.18 0 0" />
  </joint>
  <link name="l_gripper_tool_frame">
  </link>
  <joint name="l_gripper_l_finger_joint" type="revolute">
    <parent link="l_gripper_palm_link" />
    <child link="l_gripper_l_finger_link" />
    <origin rpy="0 0 0" xyz="0.07691 0.01 0" />
    <axis xyz="0 0 1" />
    <limit effort="1000.0" lower="0.0" upper="0.548" velocity="0.5" />
    <dynamics damping="0.02" />
  </joint>
  <link name="l_gripper_l_finger_link">
    <inertial>
      <mass value="0.17126" />
      <origin rpy="0 0 0" xyz="0.03598 0.01730 -0.00164" />
      <inertia ixx="0.00007756198" ixy="0.00000149095" ixz="-0.00000983385" iyy="0.00019708305" iyz="-0.00000306125" izz="0.00018105446" />
    </inertial>
    <!-- proximal finger, x 0.008..0.083 -->
    <visual>
      <origin xyz="0.0455 0.004 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.075 0.014 0.024"/>
      </geometry>
      <material name="Green"/>
    </visual>
    <collision>
      <origin xyz="0.0455 0.004 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.075 0.014 0.024"/>
      </geometry>
    </collision>
  </link>
  <joint name="l_gripper_r_finger_joint" type="revolute">
    <parent link="l_gripper_palm_link" />
    <child link="l_gripper_r_finger_link" />
    <origin rpy="0 0 0" xyz="0.07691 -0.01 0" />
    <axis xyz="0 0 -1" />
    <limit effort="1000.0" lower="0.0" upper="0.548" velocity="0.5" />
    <mimic joint="l_gripper_l_finger_joint" multiplier="1" offset="0" />
    <dynamics damping="0.02" />
  </joint>
  <link name="l_gripper_r_finger_link">
    <inertial>
      <mass value="0.17389" />
      <origin rpy="0 0 0" xyz="0.03576 -0.01736 -0.00095" />
      <inertia ixx="0.00007738410" ixy="-0.00000209309" ixz="-0.00000836228" iyy="0.00019847383" iyz="0.00000246110" izz="0.00018106988" />
    </inertial>
    <!-- proximal finger (mirror of l_finger) -->
    <visual>
      <origin xyz="0.0455 -0.004 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.075 0.014 0.024"/>
      </geometry>
      <material name="Green"/>
    </visual>
    <collision>
      <origin xyz="0.0455 -0.004 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.075 0.014 0.024"/>
      </geometry>
    </collision>
  </link>
  <joint name="l_gripper_l_finger_tip_joint" type="revolute">
    <parent link="l_gripper_l_finger_link" />
    <child link="l_gripper_l_finger_tip_link" />
    <origin rpy="0 0 0" xyz="0.09137 0.00495 0" />
    <axis xyz="0 0 -1" />
    <limit effort="1000.0" lower="0.0" upper="0.548" velocity="0.5" />
    <mimic joint="l_gripper_l_finger_joint" multiplier="1" offset="0" />
    <dynamics damping="0.001" />
  </joint>
  <link name="l_gripper_l_finger_tip_link">
    <inertial>
      <mass value="0.04419" />
      <origin rpy="0 0 0" xyz="0.00423 0.00284 0.0" />
      <inertia ixx="0.00000837047" ixy="0.00000583632" ixz="0.0" iyy="0.00000987067" iyz="0.0" izz="0.00001541768" />
    </inertial>
    <!-- finger tip pad; inner face 1.5 mm short of the centre line when closed -->
    <visual>
      <origin xyz="0.021 -0.00575 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.038 0.0155 0.02"/>
      </geometry>
      <material name="Green"/>
    </visual>
    <collision>
      <origin xyz="0.021 -0.00575 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.038 0.0155 0.02"/>
      </geometry>
    </collision>
  </link>
  <joint name="l_gripper_r_finger_tip_joint" type="revolute">
    <parent link="l_gripper_r_finger_link" />
    <child link="l_gripper_r_finger_tip_link" />
    <origin rpy="0 0 0" xyz="0.09137 -0.00495 0" />
    <axis xyz="0 0 1" />
    <limit effort="1000.0" lower="0.0" upper="0.548" velocity="0.5" />
    <mimic joint="l_gripper_l_finger_joint" multiplier="1" offset="0" />
    <dynamics damping="0.001" />
  </joint>
  <link name="l_gripper_r_finger_tip_link">
    <inertial>
      <mass value="0.04419" />
      <origin rpy="0 0 0" xyz="0.00423 -0.00284 0.0" />
      <inertia ixx="0.00000837047" ixy="-0.00000583632" ixz="0.0" iyy="0.00000987067" iyz="0.0" izz="0.00001541768" />
    </inertial>
    <!-- finger tip pad (mirror of l_finger_tip) -->
    <visual>
      <origin xyz="0.021 0.00575 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.038 0.0155 0.02"/>
      </geometry>
      <material name="Green"/>
    </visual>
    <collision>
      <origin xyz="0.021 0.00575 0" rpy="0 0 0"/>
      <geometry>
        <box size="0.038 0.0155 0.02"/>
      </geometry>
    </collision>
  </link>
</robot>
