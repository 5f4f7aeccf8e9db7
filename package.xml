<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rcac_friction_ros</name>
  <version>0.1.0</version>
  <description>Retrospective cost adaptive control of mass-spring systems with unknown hysteretic
    contact friction (Dahl, LuGre, Maxwell-slip): numerical core, offline simulator and ROS 2
    nodes.</description>
  <maintainer email="dev@rcac-friction.invalid">rcac_friction_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every third-party import of the package (exec_depend) and of test/ (test_depend) is
       declared here; test/test_dependencies.py checks both ways (missing and unused) and holds
       the import name -> rosdep key table. requirements.txt pins the versions CI tests. -->

  <!-- ROS 2 (nodes/, scenarios/examples.py) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <!-- Numerical core, scenarios, plots -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- rosdep resolves python3-numba on Debian and Ubuntu only (elsewhere: pip install numba) -->
  <exec_depend>python3-numba</exec_depend>

  <!-- Recording stack (recording/, the recorder and replay nodes; never the loop nodes) -->
  <!-- pip package mcap: no rosdep key exists, python3-<name>-pip convention -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <!-- pip package rosbags (import rosbags): the rosdep key is a pip key -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- zstandard and lz4 (recording/mcap_file.py): named after the Debian/Ubuntu packages
       python3-zstandard and python3-lz4; rosdistro has no key for them yet (pip: zstandard,
       lz4, which pip install mcap also brings) -->
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>

  <!-- rcac-sweep on a Dask cluster (sweep/runners.py, imported there only): pip package
       distributed (import distributed, which brings dask); no rosdep key exists,
       python3-<name>-pip convention -->
  <exec_depend>python3-distributed-pip</exec_depend>

  <!-- Optional, for the live_view node only (imported in its main): pip package foxglove-sdk
       (import foxglove); no rosdep key exists, python3-<name>-pip convention -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <!-- pytest plugins used through configuration, not imports: pytest-timeout (pyproject.toml
       timeout), pytest-xdist (scripts/test.sh runs pytest on two workers) -->
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-pytest-xdist</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <!-- pip package mcap-ros2-support (import mcap_ros2): the rosdep key is a pip key -->
  <test_depend>mcap-ros2-support</test_depend>
  <!-- the Foxglove WebSocket client of test_live_view.py -->
  <test_depend>python3-websockets</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
