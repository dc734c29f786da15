<?xml version="1.0"?>
<!--
  Folding chair for the multi-step manipulation planner (a PR2 folds and unfolds it).

  Frames (all links): x = forward, the direction the seat sticks out from the back; y = left;
  z = up. The chair origin (chair_back frame) is on the floor, midway between the two back legs.

  Links and joints:
  * chair_back (base link, never moves): the back frame. Two uprights (25 mm tubes) at
    y = +-0.21 from the floor (z = 0) to z = 0.95 (they are also the back legs), a top bar along
    y at z = 0.95, a backrest panel (y +-0.17) between the uprights for z = 0.72..0.94.
    The back is 0.95 m tall (not 0.85) so that the folded seat, whose front tube rises to
    z = 0.89, stays clear of a hand holding the top bar: the back can be held through the whole
    fold.
  * chair_seat on seat_joint (revolute, parent chair_back, pivot at (0.03, 0, 0.45), axis
    (0, -1, 0)): angle 0 = unfolded (seat horizontal); a POSITIVE angle lifts the front edge,
    i.e. folds the chair; upper limit 1.5 rad = folded (seat near vertical, top face against the
    backrest side). Seat frame: a 25 mm tube frame with its top at z = 0: the front
    edge tube along y at x = 0.44, z = -0.0125, and side tubes along x at y = +-0.1725
    (x 0.02..0.45); a 0.02 thick board (x 0.02..0.40, y +-0.155, top face at z = 0) inside it.
    The front tube stands 0.035 proud of the board so fingers can close around it from above or
    below.
  * chair_legs on legs_joint (revolute, parent chair_back, pivot at (0.02, 0, 0.32), axis
    (0, 1, 0)), a MIMIC of seat_joint with multiplier 0.6, offset 0: as the seat folds up the leg
    frame swings down and back under it; at the fully folded seat (1.5 rad) the legs are at
    0.9 rad, i.e. hanging straight down beside the back legs. Legs frame (unfolded): two leg tubes
    (outside the back uprights, at y = +-0.235) from the pivot to the feet at (0.40, +-0.235, -0.32) (chair x = 0.42 on the floor), front
    struts from the feet up to an upper crossbar at (0.42, 0, 0.06) (0.38 above the floor, about
    0.07 m below the seat front tube), and a lower crossbar at (0.30, 0, -0.24) (0.08 above the
    floor).

  The upper crossbar and the front struts sit right under the seat front tube while the chair is
  unfolded, so a gripper cannot take the seat front from below until the seat has been lifted part
  way (the extra step the planner must discover).

  Kinematic simplification: the back is fixed to the world, and the leg frame turns about a fixed
  pivot, so while folding its feet leave the floor plane (they swing down-and-back below it, by up
  to ~0.19 m at full fold). The chair has no floor contact model; do not collide chair_legs with
  a floor.

  Geometry is primitives only (boxes and cylinders; URDF cylinders lie along local z and are
  turned with rpy). Seat and legs are free of collision with each other over the whole fold; they
  touch chair_back only at their hinges (adjacent links). Masses are rough (steel tube chair,
  about 5.5 kg in all) and are there only so that tools that need <inertial> are happy.
-->
<robot name="folding_chair">
  <material name="Steel">
    <color rgba="0.6 0.6 0.65 1"/>
  </material>
  <material name="Wood">
    <color rgba="0.7 0.5 0.3 1"/>
  </material>
  <link name="chair_back">
    <inertial>
      <mass value="2.5"/>
      <origin xyz="0 0 0.5" rpy="0 0 0"/>
      <inertia ixx="0.25" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.05"/>
    </inertial>
    <!-- left upright (also the left back leg), floor to top bar -->
    <visual>
      <origin xyz="0 0.21 0.475" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.95"/>
      </geometry>
      <material name="Steel"/>
    </visual>
    <collision>
      <origin xyz="0 0.21 0.475" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.95"/>
      </geometry>
    </collision>
    <!-- right upright (also the right back leg) -->
    <visual>
      <origin xyz="0 -0.21 0.475" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.95"/>
      </geometry>
      <material name="Steel"/>
    </visual>
    <collision>
      <origin xyz="0 -0.21 0.475" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.95"/>
      </geometry>
    </collision>
    <!-- top bar at z = 0.95 -->
    <visual>
      <origin xyz="0 0 0.95" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.445"/>
      </geometry>
      <material name="Steel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.95" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.445"/>
      </geometry>
    </collision>
    <!-- backrest panel between the uprights, z 0.72..0.94, y +-0.17 (clear of a hand around an upright) -->
    <visual>
      <origin xyz="0 0 0.83" rpy="0 0 0"/>
      <geometry>
        <box size="0.012 0.34 0.22"/>
      </geometry>
      <material name="Steel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.83" rpy="0 0 0"/>
      <geometry>
        <box size="0.012 0.34 0.22"/>
      </geometry>
    </collision>
  </link>
  <joint name="seat_joint" type="revolute">
    <parent link="chair_back"/>
    <child link="chair_seat"/>
    <origin xyz="0.03 0 0.45" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="1.5" velocity="1.0" effort="50"/>
  </joint>
  <link name="chair_seat">
    <inertial>
      <mass value="1.5"/>
      <origin xyz="0.23 0 -0.015" rpy="0 0 0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.025" iyz="0" izz="0.04"/>
    </inertial>
    <!-- seat board inside the tube frame: x 0.02..0.40, y +-0.155, top face at z = 0 -->
    <visual>
      <origin xyz="0.21 0 -0.01" rpy="0 0 0"/>
      <geometry>
        <box size="0.38 0.31 0.02"/>
      </geometry>
      <material name="Wood"/>
    </visual>
    <collision>
      <origin xyz="0.21 0 -0.01" rpy="0 0 0"/>
      <geometry>
        <box size="0.38 0.31 0.02"/>
      </geometry>
    </collision>
    <!-- front edge tube (x = 0.44, top flush with the board; grasped from above and from below) -->
    <visual>
      <origin xyz="0.44 0 -0.0125" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.37"/>
      </geometry>
      <material name="Wood"/>
    </visual>
    <collision>
      <origin xyz="0.44 0 -0.0125" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.37"/>
      </geometry>
    </collision>
    <!-- left side tube (y = +0.1725) -->
    <visual>
      <origin xyz="0.23625 0.1725 -0.0125" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.4325"/>
      </geometry>
      <material name="Wood"/>
    </visual>
    <collision>
      <origin xyz="0.23625 0.1725 -0.0125" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.4325"/>
      </geometry>
    </collision>
    <!-- right side tube (y = -0.1725) -->
    <visual>
      <origin xyz="0.23625 -0.1725 -0.0125" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.4325"/>
      </geometry>
      <material name="Wood"/>
    </visual>
    <collision>
      <origin xyz="0.23625 -0.1725 -0.0125" rpy="0 1.570796327 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.4325"/>
      </geometry>
    </collision>
  </link>
  <joint name="legs_joint" type="revolute">
    <parent link="chair_back"/>
    <child link="chair_legs"/>
    <origin xyz="0.02 0 0.32" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="1.0" velocity="1.0" effort="50"/>
    <mimic joint="seat_joint" multiplier="0.6" offset="0"/>
  </joint>
  <link name="chair_legs">
    <inertial>
      <mass value="1.5"/>
      <origin xyz="0.25 0 -0.12" rpy="0 0 0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.04"/>
    </inertial>
    <!-- leg tube, pivot to foot (y = +0.23) -->
    <visual>
      <origin xyz="0.2 0.235 -0.16" rpy="0 2.245537269 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.51225"/>
      </geometry>
      <material name="Steel"/>
    </visual>
    <collision>
      <origin xyz="0.2 0.235 -0.16" rpy="0 2.245537269 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.51225"/>
      </geometry>
    </collision>
    <!-- leg tube, pivot to foot (y = -0.23) -->
    <visual>
      <origin xyz="0.2 -0.235 -0.16" rpy="0 2.245537269 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.51225"/>
      </geometry>
      <material name="Steel"/>
    </visual>
    <collision>
      <origin xyz="0.2 -0.235 -0.16" rpy="0 2.245537269 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.51225"/>
      </geometry>
    </collision>
    <!-- front strut, foot up to the upper crossbar (y = +0.23) -->
    <visual>
      <origin xyz="0.41 0.235 -0.13" rpy="0 0.05258306161 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.380526"/>
      </geometry>
      <material name="Steel"/>
    </visual>
    <collision>
      <origin xyz="0.41 0.235 -0.13" rpy="0 0.05258306161 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.380526"/>
      </geometry>
    </collision>
    <!-- front strut, foot up to the upper crossbar (y = -0.23) -->
    <visual>
      <origin xyz="0.41 -0.235 -0.13" rpy="0 0.05258306161 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.380526"/>
      </geometry>
      <material name="Steel"/>
    </visual>
    <collision>
      <origin xyz="0.41 -0.235 -0.13" rpy="0 0.05258306161 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.380526"/>
      </geometry>
    </collision>
    <!-- lower crossbar, about 0.08 m above the floor when unfolded -->
    <visual>
      <origin xyz="0.3 0 -0.24" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.495"/>
      </geometry>
      <material name="Steel"/>
    </visual>
    <collision>
      <origin xyz="0.3 0 -0.24" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.495"/>
      </geometry>
    </collision>
    <!-- upper crossbar, about 0.07 m below the seat front tube when unfolded -->
    <visual>
      <origin xyz="0.42 0 0.06" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.495"/>
      </geometry>
      <material name="Steel"/>
    </visual>
    <collision>
      <origin xyz="0.42 0 0.06" rpy="1.570796327 0 0"/>
      <geometry>
        <cylinder radius="0.0125" length="0.495"/>
      </geometry>
    </collision>
  </link>
</robot>
