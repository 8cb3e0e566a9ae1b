<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>irldc_ros_base</name>
  <version>0.1.0</version>
  <description>The ROS 2 ground every node of the workspace stands on (the learner's nodes in irldc_ros and the e-puck stand-in in epuck_sim): the topic table with names, types and QoS, parameters declared with descriptors, diagnostics and their rejection counts, the node main and its clean shutdown, stamps and planar orientations.</description>
  <maintainer email="team@irldc.dev">IRLDC team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>irldc_core</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
