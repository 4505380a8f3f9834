"""ROS-free core of argo_map_server (no rclpy, no *_msgs imports)."""
