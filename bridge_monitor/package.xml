<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bridge_monitor</name>
  <version>0.1.0</version>
  <description>Monitor for the controlled bridge: running statistics, control power, output-only identification, flutter margin; bag recorder, player and reports.</description>
  <maintainer email="bridge-control@example.org">Bridge control developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>bridge_graph</exec_depend>
  <exec_depend>bridge_msgs</exec_depend>
  <exec_depend>bridge_controller</exec_depend>
  <exec_depend>bridge_plant</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
