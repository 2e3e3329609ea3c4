<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tactile_experiments</name>
  <version>0.1.0</version>
  <description>The paper's experiments: the ICRA 2017 figures, results.json and report, comparison classifiers.</description>
  <maintainer email="maintainers@tactile-skin.dev">Tactile Skin Maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>tactile_common</exec_depend>
  <exec_depend>tactile_sim</exec_depend>
  <exec_depend>tactile_cs</exec_depend>
  <exec_depend>tactile_classify</exec_depend>
  <!-- Python: rosdep keys (ros/rosdistro, or rosdep/tactile.yaml at the repository root) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-sklearn</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-distributed-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
