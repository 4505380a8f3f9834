"""Launch map_server_node with config/map_server.yaml; override e.g.
``map_path:=/data/av2/sensor/<log>/map city:=PIT``."""

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    try:
        from ament_index_python.packages import get_package_share_directory

        params = str(Path(get_package_share_directory("argo_map_server")) / "config" / "map_server.yaml")
    except Exception:  # source checkout
        params = str(Path(__file__).resolve().parents[1] / "config" / "map_server.yaml")
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "map_path", description="AV1 map dir, AV2 log map dir or centerline npz(s)"
            ),
            DeclareLaunchArgument("city", default_value=""),
            Node(
                package="argo_map_server",
                executable="map_server_node",
                name="map_server",
                output="screen",
                parameters=[
                    params,
                    {"map_path": LaunchConfiguration("map_path"), "city": LaunchConfiguration("city")},
                ],
            ),
        ]
    )
