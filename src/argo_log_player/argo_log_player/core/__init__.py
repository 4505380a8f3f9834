"""ROS-free core of argo_log_player (no rclpy, no *_msgs imports)."""
