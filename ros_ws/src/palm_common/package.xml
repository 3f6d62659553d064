<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>palm_common</name>
  <version>0.1.0</version>
  <description>ROS glue every palm pickup node shares: QoS profiles by meaning, inputs read when needed (polled subscriptions), the spin loop, angle and quaternion helpers.</description>
  <maintainer email="maintainers@palm-pickup.dev">Palm pickup maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>std_msgs</test_depend>

  <!-- test/test_lint.py runs ruff (requirements.lock pins it; no rosdep key, so no test_depend) -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
