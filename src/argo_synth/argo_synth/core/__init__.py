"""ROS-free core of argo_synth (no rclpy, no *_msgs imports)."""
