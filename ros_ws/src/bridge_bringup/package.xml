<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bridge_bringup</name>
  <version>0.1.0</version>
  <description>The bridge graph's system layer: scenarios and their parameter checks, the graph runner (bridge-run), node grouping, simulated bags and the command lines bridge-sim, bridge-analyze and bridge-tls (TLS links: the authority, host certificates, Fast DDS profiles).</description>
  <maintainer email="bridge-control@example.org">Bridge control developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>bridge_graph</exec_depend>
  <exec_depend>bridge_msgs</exec_depend>
  <exec_depend>bridge_controller</exec_depend>
  <exec_depend>bridge_plant</exec_depend>
  <exec_depend>bridge_monitor</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-cryptography</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
