<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>smnac_ros</name>
  <version>0.1.0</version>
  <description>
    Sliding mode neuro-adaptive control (SMNAC) of a Pioneer-style differential-drive robot:
    a simulated Pioneer 2DX, a reference trajectory publisher, the kinematic controller, the
    SMNAC dynamic controller with the Sw1 switch, and rosbag2 recording, playback and reports.
  </description>
  <maintainer email="smnac-ros@example.com">smnac_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- rosbags (pure-Python rosbag2 reader/writer) has no Debian package on Ubuntu 24.04, so it
       is a pip rosdep key in the rosdistro "python3-NAME-pip" style. If your rosdep sources do
       not resolve it, install it by hand: `pip install rosbags`. -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- apsw (imported by smnac_ros.bag.errors for the errors of rosbags' sqlite3 reader) has no
       rosdep key (rosdistro's rosdep/python.yaml lists none, apt or pip), so none is declared
       here: rosbags requires apsw, so python3-rosbags-pip (or `pip install rosbags`) installs
       it; setup.py's install_requires names it. -->
  <!-- mcap is needed only by smnac_ros.bag.recovery.recover_bag for MCAP files (pip install mcap). -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <!-- mujoco is optional: only smnac_ros.plants (the MuJoCo plant of tests and benchmarks)
       imports it, on first use (setup.py extra `mujoco`, `pip install mujoco`). rosdistro's
       rosdep/python.yaml has the pip key python3-mujoco-pip (debian, ubuntu: pip mujoco), not
       declared here so that a robot's install does not pull in a physics engine; the
       Makefile's venv installs it for test/test_mujoco_base.py. -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
