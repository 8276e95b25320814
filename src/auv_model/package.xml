<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>auv_model</name>
  <version>0.1.0</version>
  <description>ROS-free models the graph shares: the REMUS 100 coefficients, the vehicle state layout, the model terms, the hull capsule and the obstacle world.</description>
  <maintainer email="auv-pathfollow@example.org">auv-pathfollow maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>auv_common</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
