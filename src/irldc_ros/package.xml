<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>irldc_ros</name>
  <version>0.1.0</version>
  <description>ROS 2 nodes for teaching a robot by demonstrations and critiques (IRLDC): learner, reward estimator, keyboard and simulated teachers, rosbag2 recorder and player; the e-puck's arena body, motion primitives and OpenCV overhead-camera tracker (a real arena needs no simulator).</description>
  <maintainer email="team@irldc.dev">IRLDC team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>irldc_core</exec_depend>
  <exec_depend>irldc_ros_base</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-tornado</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
