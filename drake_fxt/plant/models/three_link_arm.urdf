<?xml version="1.0"?>
<!--
  A 3-link planar arm moving in the vertical y-z plane, in the conventions of
  two_link_arm.sdf: every joint axis is +x, link i points along its own +y
  axis, so q1 is measured from the horizontal +y axis and a positive angle
  raises the arm against gravity (-z).  The base is welded to the world.

  Each link is a uniform box of square cross-section w = 0.05 m, length l_i
  along y and mass m_i; its centre of mass is at l_i / 2 and its inertia about
  the centre of mass is
      ixx = izz = m_i (l_i^2 + w^2) / 12,   iyy = m_i (2 w^2) / 12.
      link1: l = 0.6 m, m = 3.0 kg: ixx = izz = 0.090625,  iyy = 0.00125
      link2: l = 0.5 m, m = 2.0 kg: ixx = izz = 0.0420833, iyy = 0.000833333
      link3: l = 0.4 m, m = 1.0 kg: ixx = izz = 0.0135417, iyy = 0.000416667
  Holding the arm horizontal against g = 9.81 m/s^2 takes 38.3, 11.8 and
  1.96 N m at joints 1, 2 and 3; the effort limits (80, 40, 15 N m) leave a
  margin of about 2.1, 3.4 and 7.6 times that for tracking.

  Effort limits reach Drake through the <transmission> elements (one actuator
  per joint).  drake_fxt.plant.model.load_model reads them and then removes
  them from the plant, so saturation belongs to the diagram alone (a
  continuous MultibodyPlant would clamp at them silently).  The position and
  velocity limits are data for the controller's set-up; the continuous plant
  does not enforce them.  No collision geometry: the replay needs visuals only.
-->
<robot name="three_link_arm">
  <material name="base_grey"><color rgba="0.35 0.35 0.35 1"/></material>
  <material name="link_blue"><color rgba="0.2 0.4 0.8 1"/></material>
  <material name="link_orange"><color rgba="0.9 0.5 0.1 1"/></material>
  <material name="link_green"><color rgba="0.2 0.7 0.3 1"/></material>
  <material name="joint_dark"><color rgba="0.1 0.1 0.1 1"/></material>

  <link name="world"/>
  <link name="base">
    <visual>
      <origin xyz="0 0 -0.05"/>
      <geometry><box size="0.12 0.12 0.1"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>
  <joint name="base_weld" type="fixed">
    <parent link="world"/>
    <child link="base"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0 0.3 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.090625" iyy="0.00125" izz="0.090625" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0.3 0"/>
      <geometry><box size="0.05 0.6 0.05"/></geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.08"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.9" upper="2.9" effort="80" velocity="3.0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0 0.25 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0420833" iyy="0.000833333" izz="0.0420833" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0.25 0"/>
      <geometry><box size="0.05 0.5 0.05"/></geometry>
      <material name="link_orange"/>
    </visual>
    <visual>
      <origin rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.075"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0.6 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.9" upper="2.9" effort="40" velocity="3.5"/>
  </joint>

  <link name="link3">
    <inertial>
      <origin xyz="0 0.2 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0135417" iyy="0.000416667" izz="0.0135417" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0.2 0"/>
      <geometry><box size="0.05 0.4 0.05"/></geometry>
      <material name="link_green"/>
    </visual>
    <visual>
      <origin rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.035" length="0.07"/></geometry>
      <material name="joint_dark"/>
    </visual>
    <visual>
      <origin xyz="0 0.4 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0.5 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.9" upper="2.9" effort="15" velocity="4.0"/>
  </joint>

  <transmission name="joint1_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint1"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="joint1_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="joint2_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint2"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="joint2_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="joint3_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="joint3"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="joint3_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <!-- The tip of link 3 (0.4 m along its axis): a massless frame for a payload,
       the tip path of the replay and plots. -->
  <link name="tip"/>
  <joint name="tip_weld" type="fixed">
    <parent link="link3"/>
    <child link="tip"/>
    <origin xyz="0 0.4 0" rpy="0 0 0"/>
  </joint>
</robot>
