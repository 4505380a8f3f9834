"""ROS-free core of argo_forecaster (no rclpy, no *_msgs imports)."""
