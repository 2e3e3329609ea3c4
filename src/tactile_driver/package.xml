<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tactile_driver</name>
  <version>0.1.0</version>
  <description>Serial tactile skin driver: a CRC-checked binary frame format, device-to-ROS time mapping, reconnects, per-taxel calibration with a tare service, skin-side compressed measurements.</description>
  <maintainer email="maintainers@tactile-skin.dev">Tactile Skin Maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>tactile_common</exec_depend>
  <exec_depend>tactile_cs</exec_depend>
  <!-- Python: rosdep keys (ros/rosdistro, or rosdep/tactile.yaml at the repository root) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-serial</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
