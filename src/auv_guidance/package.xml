<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>auv_guidance</name>
  <version>0.1.0</version>
  <description>Waypoint path following guidance: path-frame errors, LOS and MPC kinematic laws, real-time obstacle penalty.</description>
  <maintainer email="auv-pathfollow@example.org">auv-pathfollow maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>auv_common</exec_depend>
  <exec_depend>auv_model</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-qpsolvers-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
