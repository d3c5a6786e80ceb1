<?xml version="1.0"?>
<!-- The ROS package roslaunch finds duckiebot-node in: put the binary
     beside this file (the Dockerfile does) and this folder on
     ROS_PACKAGE_PATH. -->
<package format="2">
  <name>duckiebot_odometry</name>
  <version>0.1.0</version>
  <description>Wheel (and gyro-aided) odometry of a Duckiebot: duckiebot-node, the numbers of `duckiebot odometry` live.</description>
  <maintainer email="duckiebot@example.org">duckiebot developers</maintainer>
  <license>MIT OR Apache-2.0</license>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
</package>
