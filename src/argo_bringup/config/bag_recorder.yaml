# Defaults of bag_recorder_node (the ROS-less stand-in for `ros2 bag record`).
bag_recorder:
  ros__parameters:
    output: out/bag             # rosbag2 directory (written as <output>.partial, renamed when closed)
    topics: [""]                # topics to record; [""] = every topic
    exclude: ["/rosout", "/parameter_events"]
    storage: mcap               # mcap | sqlite3
    discovery_period_s: 0.25
