"""On the tractor: can_bridge on SocketCAN can0 and the controller, parameters from config/hydrodrive.yaml.

    ros2 launch hydrodrive_ros vehicle.launch.py [channel:=can0] [params_file:=/path/to/hydrodrive.yaml]
"""

from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution

PACKAGE = "hydrodrive_ros"


def generate_launch_description() -> LaunchDescription:
    params_file = LaunchConfiguration("params_file")
    interface = LaunchConfiguration("interface")
    channel = LaunchConfiguration("channel")
    use_sim_time = LaunchConfiguration("use_sim_time")
    return LaunchDescription([
        DeclareLaunchArgument(
            "params_file", default_value=PathJoinSubstitution([FindPackageShare(PACKAGE), "config", "hydrodrive.yaml"]),
            description="ROS 2 parameter file for all hydrodrive nodes"),
        DeclareLaunchArgument("interface", default_value="socketcan", description="python-can interface"),
        DeclareLaunchArgument("channel", default_value="can0", description="CAN channel (can0 on the vehicle)"),
        DeclareLaunchArgument("use_sim_time", default_value="false", description="run on /clock"),
        Node(
            package=PACKAGE, executable="can_bridge", name="can_bridge", output="screen",
            parameters=[params_file, {"interface": interface, "channel": channel, "use_sim_time": use_sim_time}],
        ),
        Node(
            package=PACKAGE, executable="controller", name="controller", output="screen",
            parameters=[params_file, {"use_sim_time": use_sim_time}],
        ),
    ])
