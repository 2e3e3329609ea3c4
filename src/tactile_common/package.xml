<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tactile_common</name>
  <version>0.1.0</version>
  <description>The library every tactile skin node uses: the topic contract, QoS, message conversions, parameters, diagnostics, the node main, middleware workarounds.</description>
  <maintainer email="maintainers@tactile-skin.dev">Tactile Skin Maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <!-- Python: rosdep keys (ros/rosdistro, or rosdep/tactile.yaml at the repository root) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba-pip</exec_depend>
  <exec_depend>python3-pydantic-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
