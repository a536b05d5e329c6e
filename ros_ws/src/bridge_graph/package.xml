<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bridge_graph</name>
  <version>0.1.0</version>
  <description>The bridge graph's contract: cable ids, topic names and types, frames, tendon modes and diagnostic levels, stamp conversion and unit constants. The contract and the parameter schemas are pure Python; ros_params declares a node's parameters from its schema. The bottom of the stack.</description>
  <maintainer email="bridge-control@example.org">Bridge control developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>bridge_msgs</test_depend>
  <test_depend>diagnostic_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
