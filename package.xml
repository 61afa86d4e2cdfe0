<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>primlafd_ros</name>
  <version>0.1.0</version>
  <description>
    Prim-LAfD: learn and adapt primitive-based insertion skills from demonstrations. A MuJoCo
    stand-in for a FANUC LR Mate 200iD with an ATI Mini45, a Cartesian impedance controller,
    the insertion primitives, MCAP demonstration bags, and Bayesian optimisation of the primitives.
  </description>
  <maintainer email="maintainers@primlafd.invalid">primlafd_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-shapely</exec_depend>
  <exec_depend>python3-sklearn</exec_depend>
  <!-- not in rosdep: installed with pip (see README) -->
  <!-- mujoco, scikit-optimize, mcap, mcap-ros2-support -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
