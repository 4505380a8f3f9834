"""Shared pieces of the Argoverse ROS 2 suite.

``argo_common.core`` is ROS-free (numpy/scipy only): geometry, typing aliases, object states,
sample-data lookup. ``argo_common.ros`` holds the rclpy-side helpers (message conversions, QoS).
"""
