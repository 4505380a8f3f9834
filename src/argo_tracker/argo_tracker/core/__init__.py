"""ROS-free core of argo_tracker (no rclpy, no *_msgs imports)."""
