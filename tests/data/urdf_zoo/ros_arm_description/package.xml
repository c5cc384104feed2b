<?xml version="1.0"?>
<package format="3">
  <name>ros_arm_description</name>
  <version>0.1.0</version>
  <description>The ROS-style 6R arm of symcal's URDF zoo test, as a xacro package.</description>
  <maintainer email="symcal@example.org">symcal</maintainer>
  <license>BSD-3-Clause</license>
  <exec_depend>xacro</exec_depend>
</package>
