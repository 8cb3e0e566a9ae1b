<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>epuck_sim</name>
  <version>0.1.0</version>
  <description>A pybullet e-puck in a coloured arena with an overhead camera (the sim node: cmd_vel in, odom, camera and clock out), the stand-in for a real e-puck and webcam; the tracker, arena body and motion primitives it is driven with are irldc_ros's.</description>
  <maintainer email="team@irldc.dev">IRLDC team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>irldc_core</exec_depend>
  <exec_depend>irldc_ros_base</exec_depend>
  <exec_depend>irldc_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-pybullet-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
