"""bag_recorder_node alone (a ROS-less stand-in for ``ros2 bag record``; on Jazzy you may prefer
``ros2 bag record -a -s mcap``)."""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [
            DeclareLaunchArgument("output", default_value="out/bag"),
            Node(
                package="argo_bringup",
                executable="bag_recorder_node",
                name="bag_recorder",
                output="screen",
                parameters=[
                    PathJoinSubstitution([FindPackageShare("argo_bringup"), "config", "bag_recorder.yaml"]),
                    {"output": LaunchConfiguration("output")},
                ],
            ),
        ]
    )
