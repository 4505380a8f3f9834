"""rclpy-side helpers shared by the nodes (message conversions, QoS). Not part of any core."""
