<?xml version="1.0"?>
<package format="2">
  <name>sensor_msgs</name>
  <version>0.0.0</version>
  <description>scratch</description>
  <maintainer email="a@b.c">x</maintainer>
  <license>MIT</license>
  <buildtool_depend>catkin</buildtool_depend>
  <depend>std_msgs</depend>
</package>
