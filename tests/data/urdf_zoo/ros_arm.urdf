<?xml version="1.0"?>
<!-- A 6R arm written as ROS users write them (UR5 geometry of ur_description):
     ros2_control, transmission, gazebo and mujoco blocks, each with <joint name=...>
     elements that are not joints, and a gripper with a prismatic and a mimic finger. -->
<robot name="ros_arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <mujoco>
    <compiler meshdir="meshes" balanceinertia="true" discardvisual="false"/>
    <joint name="shoulder_pan_joint" damping="not a number"/>
  </mujoco>
  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://ros_arm_description/meshes/base_link.dae"/></geometry>
      <material name="grey"/>
    </visual>
    <collision><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
    <inertial>
      <mass value="3.7"/>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="shoulder_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://ros_arm_description/meshes/shoulder_link.dae"/></geometry>
      <material name="grey"/>
    </visual>
    <collision><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
    <inertial>
      <mass value="3.2"/>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="upper_arm_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://ros_arm_description/meshes/upper_arm_link.dae"/></geometry>
      <material name="grey"/>
    </visual>
    <collision><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
    <inertial>
      <mass value="2.7"/>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="forearm_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://ros_arm_description/meshes/forearm_link.dae"/></geometry>
      <material name="grey"/>
    </visual>
    <collision><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
    <inertial>
      <mass value="2.2"/>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="wrist_1_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://ros_arm_description/meshes/wrist_1_link.dae"/></geometry>
      <material name="grey"/>
    </visual>
    <collision><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
    <inertial>
      <mass value="1.7"/>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="wrist_2_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://ros_arm_description/meshes/wrist_2_link.dae"/></geometry>
      <material name="grey"/>
    </visual>
    <collision><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
    <inertial>
      <mass value="1.2"/>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="wrist_3_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://ros_arm_description/meshes/wrist_3_link.dae"/></geometry>
      <material name="grey"/>
    </visual>
    <collision><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
    <inertial>
      <mass value="0.7"/>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="flange"/>
  <link name="tool0"/>
  <link name="finger_left">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://ros_arm_description/meshes/finger_left.dae"/></geometry>
      <material name="grey"/>
    </visual>
    <collision><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
    <inertial>
      <mass value="0.2"/>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="finger_right">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://ros_arm_description/meshes/finger_right.dae"/></geometry>
      <material name="grey"/>
    </visual>
    <collision><geometry><cylinder radius="0.06" length="0.1"/></geometry></collision>
    <inertial>
      <mass value="0.2"/>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.089159" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150.0" velocity="3.15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <transmission name="shoulder_pan_joint_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="shoulder_pan_joint">
      <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
    </joint>
    <actuator name="shoulder_pan_joint_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <gazebo reference="shoulder_link"><selfCollide>true</selfCollide></gazebo>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0.13585 0" rpy="0 1.570796327 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150.0" velocity="3.15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <transmission name="shoulder_lift_joint_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="shoulder_lift_joint">
      <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
    </joint>
    <actuator name="shoulder_lift_joint_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <gazebo reference="upper_arm_link"><selfCollide>true</selfCollide></gazebo>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0 -0.1197 0.425" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150.0" velocity="3.15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <transmission name="elbow_joint_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="elbow_joint">
      <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
    </joint>
    <actuator name="elbow_joint_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <gazebo reference="forearm_link"><selfCollide>true</selfCollide></gazebo>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="0 0 0.39225" rpy="0 1.570796327 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150.0" velocity="3.15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <transmission name="wrist_1_joint_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wrist_1_joint">
      <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
    </joint>
    <actuator name="wrist_1_joint_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <gazebo reference="wrist_1_link"><selfCollide>true</selfCollide></gazebo>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0.093 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150.0" velocity="3.15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <transmission name="wrist_2_joint_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wrist_2_joint">
      <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
    </joint>
    <actuator name="wrist_2_joint_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <gazebo reference="wrist_2_link"><selfCollide>true</selfCollide></gazebo>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.09465" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307" upper="6.283185307" effort="150.0" velocity="3.15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <transmission name="wrist_3_joint_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wrist_3_joint">
      <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
    </joint>
    <actuator name="wrist_3_joint_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <gazebo reference="wrist_3_link"><selfCollide>true</selfCollide></gazebo>
  <joint name="flange_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="flange"/>
    <origin xyz="0 0.0823 0" rpy="0 0 1.570796327"/>
  </joint>
  <joint name="tool0_joint" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0.01 -0.02 0.15" rpy="0.1 -0.2 0.3"/>
  </joint>
  <joint name="finger_left_joint" type="prismatic">
    <parent link="flange"/>
    <child link="finger_left"/>
    <origin xyz="0 0.02 0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/>
  </joint>
  <joint name="finger_right_joint" type="prismatic">
    <parent link="flange"/>
    <child link="finger_right"/>
    <origin xyz="0 -0.02 0.1" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/>
    <mimic joint="finger_left_joint" multiplier="1" offset="0"/>
  </joint>
  <ros2_control name="ros_arm" type="system">
    <hardware>
      <plugin>mock_components/GenericSystem</plugin>
      <param name="robot_ip">192.168.56.101</param>
    </hardware>
    <joint name="shoulder_pan_joint">
      <command_interface name="position">
        <param name="min">-6.283185307</param>
        <param name="max">6.283185307</param>
      </command_interface>
      <state_interface name="position"><param name="initial_value">0.0</param></state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="shoulder_lift_joint">
      <command_interface name="position">
        <param name="min">-6.283185307</param>
        <param name="max">6.283185307</param>
      </command_interface>
      <state_interface name="position"><param name="initial_value">0.0</param></state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="elbow_joint">
      <command_interface name="position">
        <param name="min">-6.283185307</param>
        <param name="max">6.283185307</param>
      </command_interface>
      <state_interface name="position"><param name="initial_value">0.0</param></state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="wrist_1_joint">
      <command_interface name="position">
        <param name="min">-6.283185307</param>
        <param name="max">6.283185307</param>
      </command_interface>
      <state_interface name="position"><param name="initial_value">0.0</param></state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="wrist_2_joint">
      <command_interface name="position">
        <param name="min">-6.283185307</param>
        <param name="max">6.283185307</param>
      </command_interface>
      <state_interface name="position"><param name="initial_value">0.0</param></state_interface>
      <state_interface name="velocity"/>
    </joint>
    <joint name="wrist_3_joint">
      <command_interface name="position">
        <param name="min">-6.283185307</param>
        <param name="max">6.283185307</param>
      </command_interface>
      <state_interface name="position"><param name="initial_value">0.0</param></state_interface>
      <state_interface name="velocity"/>
    </joint>
  </ros2_control>
  <gazebo>
    <plugin name="gazebo_ros2_control" filename="libgazebo_ros2_control.so">
      <parameters>$(find ros_arm_description)/config/controllers.yaml</parameters>
    </plugin>
    <joint name="tool_ball" type="ball">
      <parent>flange</parent><child>tool0</child>
      <origin xyz="0 0 nan"/>
    </joint>
  </gazebo>
</robot>
