<!-- duckiebot-node beside duckiebot-interface, in the robot's namespace:
       roslaunch duckiebot_odometry duckiebot_odometry.launch veh:=$VEHICLE_NAME
     Each other argument, when given (use_imu:=false), is the node's private
     parameter of that name; those not given keep the node's own defaults
     (the node's own help lists them). -->
<launch>
  <arg name="veh" default="$(optenv VEHICLE_NAME duckiebot)"/>
  <arg name="robot" default=""/>
  <arg name="calibration" default=""/>
  <arg name="calibration_dir" default=""/>
  <arg name="use_imu" default=""/>
  <arg name="fusion" default=""/>
  <arg name="method" default=""/>
  <arg name="pairing" default=""/>
  <arg name="max_gap" default=""/>
  <arg name="max_wheel_speed" default=""/>
  <arg name="covariance" default=""/>
  <arg name="timeout" default=""/>
  <arg name="stale_speed" default=""/>
  <arg name="frame_id" default=""/>
  <arg name="child_frame_id" default=""/>
  <arg name="publish_tf" default=""/>
  <group ns="$(arg veh)">
    <node pkg="duckiebot_odometry" type="duckiebot-node" name="duckiebot_odometry" output="screen">
      <param name="veh" value="$(arg veh)"/>
      <param name="robot" value="$(arg robot)" if="$(eval arg('robot') != '')"/>
      <param name="calibration" value="$(arg calibration)" if="$(eval arg('calibration') != '')"/>
      <param name="calibration_dir" value="$(arg calibration_dir)" if="$(eval arg('calibration_dir') != '')"/>
      <param name="use_imu" value="$(arg use_imu)" if="$(eval arg('use_imu') != '')"/>
      <param name="fusion" value="$(arg fusion)" if="$(eval arg('fusion') != '')"/>
      <param name="method" value="$(arg method)" if="$(eval arg('method') != '')"/>
      <param name="pairing" value="$(arg pairing)" if="$(eval arg('pairing') != '')"/>
      <param name="max_gap" value="$(arg max_gap)" if="$(eval arg('max_gap') != '')"/>
      <param name="max_wheel_speed" value="$(arg max_wheel_speed)" if="$(eval arg('max_wheel_speed') != '')"/>
      <param name="covariance" value="$(arg covariance)" if="$(eval arg('covariance') != '')"/>
      <param name="timeout" value="$(arg timeout)" if="$(eval arg('timeout') != '')"/>
      <param name="stale_speed" value="$(arg stale_speed)" if="$(eval arg('stale_speed') != '')"/>
      <param name="frame_id" value="$(arg frame_id)" if="$(eval arg('frame_id') != '')"/>
      <param name="child_frame_id" value="$(arg child_frame_id)" if="$(eval arg('child_frame_id') != '')"/>
      <param name="publish_tf" value="$(arg publish_tf)" if="$(eval arg('publish_tf') != '')"/>
    </node>
  </group>
</launch>
