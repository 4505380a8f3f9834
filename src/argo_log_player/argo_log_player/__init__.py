"""Replays Argoverse logs (AV1 tracking, AV2 sensor, AV1 forecasting CSV) as ROS 2 topics and converts them to rosbag2 MCAP."""
