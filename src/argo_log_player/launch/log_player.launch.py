"""Launch log_player_node with config/log_player.yaml; override e.g. ``log_dir:=/data/log rate:=0.5``."""

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    try:
        from ament_index_python.packages import get_package_share_directory

        params = str(Path(get_package_share_directory("argo_log_player")) / "config" / "log_player.yaml")
    except Exception:  # source checkout
        params = str(Path(__file__).resolve().parents[1] / "config" / "log_player.yaml")
    args = {
        "log_dir": "",
        "rate": "1.0",
        "loop": "false",
        "publish_clock": "true",
    }
    return LaunchDescription(
        [DeclareLaunchArgument(k, default_value=v) for k, v in args.items()]
        + [
            Node(
                package="argo_log_player",
                executable="log_player_node",
                name="log_player",
                output="screen",
                parameters=[params, {k: LaunchConfiguration(k) for k in args}],
            )
        ]
    )
