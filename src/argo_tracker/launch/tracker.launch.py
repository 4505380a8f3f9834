"""Launch tracker_node with its parameters file; ``map_path:=...`` for standalone use."""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    params = PathJoinSubstitution([FindPackageShare("argo_tracker"), "config", "tracker_node.yaml"])
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "map_path", default_value="", description="local HD map (empty: map server)"
            ),
            DeclareLaunchArgument("ground", default_value="map", description="map | plane"),
            Node(
                package="argo_tracker",
                executable="tracker_node",
                name="tracker_node",
                output="screen",
                parameters=[
                    params,
                    {
                        "map_path": LaunchConfiguration("map_path"),
                        "ground.method": LaunchConfiguration("ground"),
                    },
                ],
            ),
        ]
    )
