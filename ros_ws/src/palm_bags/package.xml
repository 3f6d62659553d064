<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>palm_bags</name>
  <version>0.1.0</version>
  <description>MCAP bag tools compatible with rosbag2: record, play, info and reindex, with loss accounting from DDS sequence numbers.</description>
  <maintainer email="maintainers@palm-pickup.dev">Palm pickup maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>palm_common</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>sim_bridge</test_depend>

  <!-- test/test_lint.py runs ruff (requirements.lock pins it; no rosdep key, so no test_depend) -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
