<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>refining_policy</name>
  <version>0.1.0</version>
  <description>Refining sequence of controllers (move-to-grasp): control-basis force/position controllers, navigation and the refining-policy state machine.</description>
  <maintainer email="maintainers@palm-pickup.dev">Palm pickup maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>palm_common</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <!-- test/test_lint.py runs ruff (requirements.lock pins it; no rosdep key, so no test_depend) -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
