<?xml version="1.0"?>
<package format="3">
  <name>nimblenav</name>
  <version>0.1.0</version>
  <description>
    Aerial-to-ground cooperative navigation without GPS: one overhead UAV picture becomes a
    map_server map (hand-crafted OpenCV pipeline or a PyTorch U-Net), scaled to the TurtleBot's
    world, shared by several namespaced TurtleBot3s that navigate it with move_base and
    fake_localization while a goal dispatcher drives every agent through actionlib.
    Python stand-ins for map_server, fake_localization, move_base and stage_ros offer the same
    ROS interfaces where the navigation stack is not installed.
  </description>
  <maintainer email="engineering@nimblenav.dev">NimbleNav engineers</maintainer>
  <license>BSD-3-Clause</license>
  <author>NimbleNav engineers</author>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>python3-setuptools</build_depend>

  <exec_depend>rospy</exec_depend>
  <exec_depend>actionlib</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>move_base_msgs</exec_depend>
  <exec_depend>map_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>xacro</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-skimage</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-pymavlink</exec_depend>
  <!-- Optional: the real navigation stack (nav:=ros) and stage (sim:=stage). -->
  <exec_depend>rviz</exec_depend>

  <test_depend>rostest</test_depend>
  <test_depend>python3-pytest</test_depend>
</package>
