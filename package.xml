<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wheelflat_ros</name>
  <version>0.1.0</version>
  <description>
    A virtual instrumented railway track: a wheel with a flat rolls over a
    track of 41 sleepers, computed with the vertical vehicle-track model of
    Bogdevičius et al. (2015) (rail as beam elements on pads, sleepers and a
    multi-layer ballast, a four-mass vehicle and a distributed wheel-rail
    contact).  The node publishes the rail-pad forces at instrumented sleepers,
    the wheel-rail contact force and the axlebox acceleration in simulated
    time, as a measuring site would; an offline command runs the same model
    without ROS.
  </description>
  <maintainer email="maintainers@wheelflat-ros.invalid">The wheelflat_ros Authors</maintainer>
  <license>Apache-2.0</license>

  <!-- upper bounds on the three whose internals the package uses (numba, rclpy, rosbags) -->
  <exec_depend version_lt="8.0.0">rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend version_lt="0.69">python3-numba</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-rich</exec_depend>
  <!-- wheelflat_ros/bags/: rosbag2 bags without a ROS install -->
  <exec_depend version_lt="0.12">python3-rosbags</exec_depend>
  <!-- bags/unfinished.py reads the MCAP file of a bag that was never closed -->
  <exec_depend>python3-mcap</exec_depend>
  <!-- wheelflat_ros/sweep/: parameter sweeps on Dask distributed, the table in Parquet -->
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-pyarrow</exec_depend>
  <!-- the table library docs/DATASETS.md loads the sweep's table with -->
  <exec_depend>python3-pandas</exec_depend>
  <!-- wheelflat-sim score: the ROC curve and its AUC (analysis/scoring.py) -->
  <exec_depend>python3-sklearn</exec_depend>
  <!-- wheelflat-sim view: the Foxglove SDK's WebSocket server (node/foxglove_bridge.py) -->
  <exec_depend>python3-foxglove-sdk</exec_depend>
  <!-- for the launch files in launch/ -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>ament_copyright</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <!-- test/test_bags.py decodes the bags with the MCAP readers too -->
  <test_depend>python3-mcap-ros2-support</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
