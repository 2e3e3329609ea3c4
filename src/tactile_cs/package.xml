<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tactile_cs</name>
  <version>0.1.0</version>
  <description>Scrambled Block Hadamard Ensemble measurements as tactile skin hardware would take them, and wavelet-sparse recovery of the full image.</description>
  <maintainer email="maintainers@tactile-skin.dev">Tactile Skin Maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>tactile_common</exec_depend>
  <!-- Python: rosdep keys (ros/rosdistro, or rosdep/tactile.yaml at the repository root) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba-pip</exec_depend>
  <exec_depend>python3-pywt</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
