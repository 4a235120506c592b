<?xml version="1.0"?>
<!--
  lasertherm's live ROS 1 node: fuses a 2D laser scan with a radiometric thermal image.

  The node is not a catkin package: `lasertherm ros1-node` with its make-package option (docs/ros.md) writes
  a launcher package lasertherm_ros (package.xml, this file, an executable that runs `lasertherm ros1-node`)
  into a folder DIR; then

    export ROS_PACKAGE_PATH=DIR:$ROS_PACKAGE_PATH
    roslaunch lasertherm_ros lasertherm_ros1.launch extrinsics:=/abs/path/extrinsics.yaml

  Outputs (private names): ~detections (std_msgs/String, one JSON object per fused pair, as `lasertherm fuse`),
  ~persons (visualization_msgs/MarkerArray in laser_frame), ~overlay (sensor_msgs/Image bgr8) and the pose of
  laser_frame in camera_frame (T_camera_laser) on /tf_static. See docs/ros.md.
-->
<launch>
  <arg name="extrinsics" doc="absolute path of the extrinsics YAML with T_camera_laser (calibrate-extrinsics output)"/>
  <arg name="camera" default="" doc="thermal camera YAML; empty: use the first CameraInfo on camera_info_topic"/>
  <arg name="scan_topic" default="/scan" doc="sensor_msgs/LaserScan or sensor_msgs/MultiEchoLaserScan"/>
  <arg name="thermal_topic" default="/thermal/image_raw" doc="Optris: /optris/thermal_image (mono16 raw, 32FC1 in °C)"/>
  <arg name="camera_info_topic" default="/thermal/camera_info"/>
  <arg name="thermal_encoding" default="optris" doc="mono16 scale: optris (raw/10-100), lepton-centikelvin or SCALE,OFFSET"/>
  <arg name="slop" default="0.015" doc="seconds: largest stamp difference of a scan/frame pair (fuse tolerance)"/>
  <arg name="queue_size" default="200" doc="thermal frames waiting for their scan (the subscriber queues are unbounded)"/>
  <arg name="pair_timeout" default="2.0" doc="seconds without a scan after which waiting frames are paired"/>
  <arg name="camera_frame" default="" doc="empty: the name stored in the extrinsics file, else thermal_optical_frame"/>
  <arg name="laser_frame" default="" doc="empty: the name stored in the extrinsics file, else laser"/>
  <arg name="band_low_c" default="28.0" doc="human surface-temperature band, °C (fuse band)"/>
  <arg name="band_high_c" default="38.0"/>
  <arg name="hottest_window_c" default="3.0" doc="the paper's window below t_max, °C (fuse window)"/>
  <arg name="laser_height_m" default="1.0" doc="scan plane above the floor, m: person markers stand on the floor"/>
  <arg name="publish_overlay" default="true"/>
  <arg name="publish_tf" default="true"/>
  <arg name="tf_laser_is_parent" default="false" doc="true: publish laser_frame -> camera_frame (the laser already has a parent)"/>
  <arg name="thermal_latency" default="" doc="camera delay: empty (stamps as they are), seconds, auto or a time-offset YAML (fuse --thermal-latency)"/>
  <arg name="auto_latency_s" default="10.0" doc="seconds of the warm-up for thermal_latency auto"/>
  <arg name="live" default="" doc="[HOST:]PORT: also serve the fuse --mcap channels to Foxglove (Foxglove WebSocket); empty: off"/>

  <node pkg="lasertherm_ros" type="lasertherm_ros1_node" name="lasertherm" output="screen" required="true">
    <param name="extrinsics_file" value="$(arg extrinsics)"/>
    <param name="camera_file" value="$(arg camera)"/>
    <param name="scan_topic" value="$(arg scan_topic)"/>
    <param name="thermal_topic" value="$(arg thermal_topic)"/>
    <param name="camera_info_topic" value="$(arg camera_info_topic)"/>
    <param name="thermal_encoding" value="$(arg thermal_encoding)"/>
    <param name="slop" value="$(arg slop)"/>
    <param name="queue_size" value="$(arg queue_size)"/>
    <param name="pair_timeout" value="$(arg pair_timeout)"/>
    <param name="camera_frame" value="$(arg camera_frame)"/>
    <param name="laser_frame" value="$(arg laser_frame)"/>
    <param name="publish_overlay" value="$(arg publish_overlay)"/>
    <param name="overlay_scale" value="2"/>
    <param name="publish_tf" value="$(arg publish_tf)"/>
    <param name="tf_laser_is_parent" value="$(arg tf_laser_is_parent)"/>
    <param name="camera_info_timeout" value="10.0"/>
    <param name="band_low_c" value="$(arg band_low_c)"/>
    <param name="band_high_c" value="$(arg band_high_c)"/>
    <param name="hottest_window_c" value="$(arg hottest_window_c)"/>
    <param name="thermal_latency" value="$(arg thermal_latency)"/>
    <param name="auto_latency_s" value="$(arg auto_latency_s)"/>
    <param name="laser_height_m" value="$(arg laser_height_m)"/>
    <param name="live" type="str" value="$(arg live)"/>
  </node>
</launch>
