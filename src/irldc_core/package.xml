<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>irldc_core</name>
  <version>0.1.0</version>
  <description>IRLDC: inverse reinforcement learning from sparse, non-optimal demonstrations and binary critiques (MLIRL, the teacher's critique model, MLIRLDC, the interactive loop, baselines, evaluation, domains). Pure Python; never imports rclpy.</description>
  <maintainer email="team@irldc.dev">IRLDC team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-numba</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
