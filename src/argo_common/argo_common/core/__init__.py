"""ROS-free shared core: geometry, typing aliases, object states, data lookup."""
