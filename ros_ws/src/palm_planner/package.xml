<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>palm_planner</name>
  <version>0.1.0</version>
  <description>Quasistatic multi-contact mechanics of the palm paper, the A* palm pickup planner and the plan_pickup node.</description>
  <maintainer email="maintainers@palm-pickup.dev">Palm pickup maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>palm_common</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- palm_planner.open_loop runs a plan in the simulator's physics core (sim_bridge.worlds, no
       ROS); the planner node itself does not need it -->
  <exec_depend>sim_bridge</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <!-- test/test_lint.py runs ruff (requirements.lock pins it; no rosdep key, so no test_depend) -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
