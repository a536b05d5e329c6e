<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bridge_plant</name>
  <version>0.1.0</version>
  <description>Bridge deck model, aerodynamics, buffeting wind, frequency-domain theory of the 1978 thesis, time-domain plant, plant node and in-process simulator.</description>
  <maintainer email="bridge-control@example.org">Bridge control developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>bridge_graph</exec_depend>
  <exec_depend>bridge_msgs</exec_depend>
  <exec_depend>bridge_controller</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
