<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>diffbot_interception</name>
  <version>0.1.0</version>
  <description>Interception-based trajectory tracking for differential-drive robots:
    reference, error-transform, FOSMC/HPTC/Kanayama controller, torque-level plant and
    MCAP recorder nodes, with an offline batch simulator and PSO gain tuning.</description>
  <maintainer email="dev@diffbot-interception.invalid">diffbot_interception developers</maintainer>
  <license>Apache-2.0</license>

  <!-- rosdep keys as ros/rosdistro defines them (rosdep/base.yaml, rosdep/python.yaml,
       jazzy/distribution.yaml); test/test_packaging.py checks that every module the
       package imports is declared here. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- pip: mcap (the MCAP library, with its zstandard and lz4 compressors) has no rosdep
       key; install it with `pip install -r requirements.txt` (or `pip install mcap`). -->
  <!-- pip: distributed (dask.distributed, for `diffbot study` on a cluster) has no rosdep
       key; `pip install "dask[distributed]"` or requirements.txt. -->
  <!-- pip: foxglove (the foxglove-sdk wheel: the live view's WebSocket server, foxglove_live)
       has no rosdep key; `pip install foxglove-sdk` or requirements.txt. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-psutil</test_depend>
  <test_depend>mcap-ros2-support</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
