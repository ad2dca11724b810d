"""Bench set-up without a tractor: the vehicle launch on vcan0 plus plant_sim simulating the wheels on the bus.

    sudo ip link add dev vcan0 type vcan && sudo ip link set up vcan0
    ros2 launch hydrodrive_ros sim.launch.py [channel:=vcan0] [params_file:=...]
"""

from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution

PACKAGE = "hydrodrive_ros"


def generate_launch_description() -> LaunchDescription:
    params_file = LaunchConfiguration("params_file")
    interface = LaunchConfiguration("interface")
    channel = LaunchConfiguration("channel")
    return LaunchDescription([
        DeclareLaunchArgument(
            "params_file", default_value=PathJoinSubstitution([FindPackageShare(PACKAGE), "config", "hydrodrive.yaml"]),
            description="ROS 2 parameter file for all hydrodrive nodes"),
        DeclareLaunchArgument("interface", default_value="socketcan", description="python-can interface"),
        DeclareLaunchArgument("channel", default_value="vcan0", description="virtual CAN channel"),
        IncludeLaunchDescription(
            PythonLaunchDescriptionSource(
                PathJoinSubstitution([FindPackageShare(PACKAGE), "launch", "vehicle.launch.py"])),
            launch_arguments={"params_file": params_file, "interface": interface, "channel": channel}.items(),
        ),
        Node(
            package=PACKAGE, executable="plant_sim", name="plant_sim", output="screen",
            parameters=[params_file, {"interface": interface, "channel": channel}],
        ),
    ])
