<?xml version="1.0"?>
<!-- The ROS-style arm of ../../ros_arm.urdf as a xacro: arguments, a macro from this
     package found by $(find), a ros2_control block from a macro. -->
<robot name="ros_arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="prefix" default=""/>
  <xacro:arg name="use_gripper" default="true"/>
  <xacro:arg name="sim_gazebo" default="false"/>
  <xacro:include filename="$(find ros_arm_description)/urdf/arm_macro.xacro"/>
  <xacro:ros_arm prefix="$(arg prefix)" gripper="$(arg use_gripper)"/>
  <xacro:if value="$(arg sim_gazebo)">
    <xacro:include filename="$(find ros_arm_gazebo)/urdf/arm.gazebo.xacro"/>
  </xacro:if>
</robot>
