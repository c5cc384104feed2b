<?xml version="1.0"?>
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="d1" value="0.089159"/>
  <xacro:property name="a2" value="0.425"/>
  <xacro:property name="a3" value="0.39225"/>
  <xacro:property name="d4" value="0.10915"/>
  <xacro:property name="d5" value="0.09465"/>
  <xacro:property name="d6" value="0.0823"/>

  <xacro:macro name="arm_link" params="name">
    <link name="${name}">
      <visual>
        <geometry><mesh filename="package://ros_arm_description/meshes/${name}.dae"/></geometry>
      </visual>
      <inertial>
        <mass value="2.0"/>
        <origin xyz="0 0 0.05" rpy="0 0 0"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
      </inertial>
    </link>
  </xacro:macro>

  <xacro:macro name="arm_joint" params="name parent child xyz rpy axis">
    <joint name="${name}" type="revolute">
      <parent link="${parent}"/>
      <child link="${child}"/>
      <origin xyz="${xyz}" rpy="${rpy}"/>
      <axis xyz="${axis}"/>
      <limit lower="${-2*pi}" upper="${2*pi}" effort="150.0" velocity="3.15"/>
    </joint>
    <transmission name="${name}_trans">
      <type>transmission_interface/SimpleTransmission</type>
      <joint name="${name}">
        <hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface>
      </joint>
      <actuator name="${name}_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
    </transmission>
  </xacro:macro>

  <xacro:macro name="ros_arm" params="prefix gripper:=true">
    <xacro:arm_link name="${prefix}base_link"/>
    <xacro:arm_link name="${prefix}shoulder_link"/>
    <xacro:arm_link name="${prefix}upper_arm_link"/>
    <xacro:arm_link name="${prefix}forearm_link"/>
    <xacro:arm_link name="${prefix}wrist_1_link"/>
    <xacro:arm_link name="${prefix}wrist_2_link"/>
    <xacro:arm_link name="${prefix}wrist_3_link"/>
    <link name="${prefix}flange"/>
    <link name="${prefix}tool0"/>
    <xacro:arm_joint name="${prefix}shoulder_pan_joint" parent="${prefix}base_link"
                     child="${prefix}shoulder_link" xyz="0 0 ${d1}" rpy="0 0 0" axis="0 0 1"/>
    <xacro:arm_joint name="${prefix}shoulder_lift_joint" parent="${prefix}shoulder_link"
                     child="${prefix}upper_arm_link" xyz="0 0.13585 0" rpy="0 ${pi/2} 0"
                     axis="0 1 0"/>
    <xacro:arm_joint name="${prefix}elbow_joint" parent="${prefix}upper_arm_link"
                     child="${prefix}forearm_link" xyz="0 -0.1197 ${a2}" rpy="0 0 0"
                     axis="0 1 0"/>
    <xacro:arm_joint name="${prefix}wrist_1_joint" parent="${prefix}forearm_link"
                     child="${prefix}wrist_1_link" xyz="0 0 ${a3}" rpy="0 ${pi/2} 0"
                     axis="0 1 0"/>
    <xacro:arm_joint name="${prefix}wrist_2_joint" parent="${prefix}wrist_1_link"
                     child="${prefix}wrist_2_link" xyz="0 ${d4 - 0.01615} 0" rpy="0 0 0"
                     axis="0 0 1"/>
    <xacro:arm_joint name="${prefix}wrist_3_joint" parent="${prefix}wrist_2_link"
                     child="${prefix}wrist_3_link" xyz="0 0 ${d5}" rpy="0 0 0" axis="0 1 0"/>
    <joint name="${prefix}flange_joint" type="fixed">
      <parent link="${prefix}wrist_3_link"/>
      <child link="${prefix}flange"/>
      <origin xyz="0 ${d6} 0" rpy="0 0 ${pi/2}"/>
    </joint>
    <joint name="${prefix}tool0_joint" type="fixed">
      <parent link="${prefix}flange"/>
      <child link="${prefix}tool0"/>
      <origin xyz="0.01 -0.02 0.15" rpy="0.1 -0.2 0.3"/>
    </joint>
    <xacro:if value="${gripper}">
      <link name="${prefix}finger_left"/>
      <link name="${prefix}finger_right"/>
      <joint name="${prefix}finger_left_joint" type="prismatic">
        <parent link="${prefix}flange"/>
        <child link="${prefix}finger_left"/>
        <origin xyz="0 0.02 0.1" rpy="0 0 0"/>
        <axis xyz="0 1 0"/>
        <limit lower="0" upper="0.04" effort="20" velocity="0.2"/>
      </joint>
      <joint name="${prefix}finger_right_joint" type="prismatic">
        <parent link="${prefix}flange"/>
        <child link="${prefix}finger_right"/>
        <origin xyz="0 -0.02 0.1" rpy="0 0 0"/>
        <axis xyz="0 -1 0"/>
        <limit lower="0" upper="0.04" effort="20" velocity="0.2"/>
        <mimic joint="${prefix}finger_left_joint" multiplier="1" offset="0"/>
      </joint>
    </xacro:if>
    <ros2_control name="${prefix}ros_arm" type="system">
      <hardware><plugin>mock_components/GenericSystem</plugin></hardware>
      <xacro:macro name="ctl" params="j">
        <joint name="${prefix}${j}">
          <command_interface name="position"/>
          <state_interface name="position"/>
        </joint>
      </xacro:macro>
      <xacro:ctl j="shoulder_pan_joint"/>
      <xacro:ctl j="shoulder_lift_joint"/>
      <xacro:ctl j="elbow_joint"/>
      <xacro:ctl j="wrist_1_joint"/>
      <xacro:ctl j="wrist_2_joint"/>
      <xacro:ctl j="wrist_3_joint"/>
    </ros2_control>
  </xacro:macro>
</robot>
