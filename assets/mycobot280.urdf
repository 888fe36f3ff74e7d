<?xml version="1.0"?>
<!--
  MyCobot280 (Elephant Robotics), written from scratch for the mycobot-twin digital twin.
  Primitive geometry only (cylinders and boxes), no meshes; collision = visual.

  Kinematics reproduce standard DH exactly, with URDF q = DH q
  (A_i = Rz(q_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)):

    joint  alpha    a [m]    d [m]     offset   q limits [rad]
      1    +pi/2    0        0.13156   0        +-2.7053
      2    0        -0.1104  0         -pi/2    +-2.7925
      3    0        -0.096   0         0        +-2.7925
      4    +pi/2    0        0.06639   -pi/2    +-2.7925
      5    -pi/2    0        0.07318   +pi/2    +-2.7925
      6    0        0        0.0436    -pi/2    +-2.9671

  Link i is the child frame of joint i (rotated by q_i about its z, which is joint i's axis).
  Joint i+1 sits in link i at xyz = (a_i cos off_i, a_i sin off_i, d_i), rpy = (alpha_i, 0, off_i);
  the fixed ee_joint applies DH row 6, so ee_link is DH frame 6 (the flange face, no tool).
  The base frame (DH frame 0) is 0.05 m above the ground plane the base stands on.
  Total mass 0.85 kg; each link's inertial is that of its primitives at uniform density.
-->
<robot name="mycobot280">

  <material name="white"><color rgba="0.92 0.92 0.92 1"/></material>
  <material name="dark_grey"><color rgba="0.2 0.2 0.22 1"/></material>
  <material name="black"><color rgba="0.15 0.15 0.15 1"/></material>

  <!-- Base: the M5 controller box (8.5 cm square) standing on the ground (bottom face at z =
       -0.0495, 0.5 mm above the ground at z = -0.05), topped by the joint-1 turntable cylinder. -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 -0.02000559674" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0002621459406" ixy="0" ixz="0"
               iyy="0.0002621459406" iyz="0" izz="0.0003303601802"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02475" rpy="0 0 0"/>
      <geometry><box size="0.085 0.085 0.0495"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.02"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.02475" rpy="0 0 0"/>
      <geometry><box size="0.085 0.085 0.0495"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.02"/></geometry>
    </collision>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.7053" upper="2.7053" velocity="3.1416" effort="2.5"/>
    <dynamics damping="0.05" friction="0.03"/>
  </joint>

  <!-- Link 1: vertical column on the joint-1 axis (z 0.02..0.12) and the joint-2 servo housing, a
       cylinder along the joint-2 axis (link1 y) centred on joint 2 at z = 0.13156. -->
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.09052" rpy="0 0 0"/>
      <mass value="0.13"/>
      <inertia ixx="0.000209448304" ixy="0" ixz="0"
               iyy="0.0002066605262" iyz="0" izz="4.022777778e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.024" length="0.1"/></geometry>
      <material name="white"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.13156" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.024" length="0.05"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.024" length="0.1"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.13156" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.024" length="0.05"/></geometry>
    </collision>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.13156" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.7925" upper="2.7925" velocity="3.1416" effort="3.0"/>
    <dynamics damping="0.05" friction="0.03"/>
  </joint>

  <!-- Link 2 (upper arm): bar from joint 2 (origin) to joint 3 at (0, 0.1104, 0) along link2 y,
       and the joint-3 servo housing along link2 z at joint 3. -->
  <link name="link2">
    <inertial>
      <origin xyz="0 0.07698947368 0" rpy="0 0 0"/>
      <mass value="0.13"/>
      <inertia ixx="0.0002005063751" ixy="0" ixz="0"
               iyy="3.381710526e-05" iyz="0" izz="0.0001972050593"/>
    </inertial>
    <visual>
      <origin xyz="0 0.0552 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.02" length="0.1104"/></geometry>
      <material name="white"/>
    </visual>
    <visual>
      <origin xyz="0 0.1104 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.024" length="0.05"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0.0552 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.02" length="0.1104"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.1104 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.024" length="0.05"/></geometry>
    </collision>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0.1104 0" rpy="0 0 -1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.7925" upper="2.7925" velocity="3.1416" effort="2.5"/>
    <dynamics damping="0.04" friction="0.02"/>
  </joint>

  <!-- Link 3 (forearm): bar from joint 3 (origin) to joint 4 at (-0.096, 0, 0) along link3 -x, and
       the joint-4 servo housing along link3 z at joint 4. -->
  <link name="link3">
    <inertial>
      <origin xyz="-0.06512355937 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="2.293716609e-05" ixy="0" ixz="0"
               iyy="0.0001187783357" iyz="0" izz="0.0001173394811"/>
    </inertial>
    <visual>
      <origin xyz="-0.048 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.096"/></geometry>
      <material name="white"/>
    </visual>
    <visual>
      <origin xyz="-0.096 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.022" length="0.044"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="-0.048 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.096"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.096 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.022" length="0.044"/></geometry>
    </collision>
  </link>

  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="-0.096 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.7925" upper="2.7925" velocity="3.1416" effort="1.5"/>
    <dynamics damping="0.02" friction="0.01"/>
  </joint>

  <!-- Link 4 (wrist 1): body along the joint-4 axis (link4 z 0.02..0.06639) from the joint-4
       housing to joint 5, and the joint-5 servo housing along the joint-5 axis (link4 x) centred
       on joint 5 at (0, 0, 0.06639). -->
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.05448585076" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="3.250777658e-05" ixy="0" ixz="0"
               iyy="3.40784518e-05" iyz="0" izz="2.093067522e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.043195" rpy="0 0 0"/>
      <geometry><cylinder radius="0.022" length="0.04639"/></geometry>
      <material name="white"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.06639" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.022" length="0.044"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.043195" rpy="0 0 0"/>
      <geometry><cylinder radius="0.022" length="0.04639"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.06639" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.022" length="0.044"/></geometry>
    </collision>
  </link>

  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.06639" rpy="1.5707963267948966 0 -1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.7925" upper="2.7925" velocity="3.1416" effort="1.2"/>
    <dynamics damping="0.02" friction="0.01"/>
  </joint>

  <!-- Link 5 (wrist 2): body along the joint-5 axis (link5 z 0.02..0.07318) to joint 6, and the
       joint-6 servo housing along the joint-6 axis (link5 -x) at joint 6, reaching 12 mm towards
       the flange (link5 x -0.012..0.022). -->
  <link name="link5">
    <inertial>
      <origin xyz="0.001949988529 0 0.056960039" rpy="0 0 0"/>
      <mass value="0.07"/>
      <inertia ixx="3.361079901e-05" ixy="0" ixz="-2.214011653e-06"
               iyy="3.335372709e-05" iyz="0" izz="1.668292808e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.04659" rpy="0 0 0"/>
      <geometry><cylinder radius="0.022" length="0.05318"/></geometry>
      <material name="white"/>
    </visual>
    <visual>
      <origin xyz="0.005 0 0.07318" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.022" length="0.034"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.04659" rpy="0 0 0"/>
      <geometry><cylinder radius="0.022" length="0.05318"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.005 0 0.07318" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.022" length="0.034"/></geometry>
    </collision>
  </link>

  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.07318" rpy="-1.5707963267948966 0 1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" velocity="3.1416" effort="1.0"/>
    <dynamics damping="0.01" friction="0.005"/>
  </joint>

  <!-- Link 6: the output flange, a short cylinder on the joint-6 axis (link6 z 0.012..0.0436)
       whose face is the end effector (DH frame 6 origin). -->
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.0278" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="7.328533333e-06" ixy="0" ixz="0"
               iyy="7.328533333e-06" iyz="0" izz="8e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0278" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.0316"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0278" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.0316"/></geometry>
    </collision>
  </link>

  <!-- End effector: DH frame 6 (flange face, LiDAR mount); no geometry. -->
  <link name="ee_link"/>

  <joint name="ee_joint" type="fixed">
    <parent link="link6"/>
    <child link="ee_link"/>
    <origin xyz="0 0 0.0436" rpy="0 0 -1.5707963267948966"/>
  </joint>
</robot>
