# Defaults of log_player_node (ros2 run argo_log_player log_player_node --ros-args --params-file ...).
log_player:
  ros__parameters:
    log_dir: ""                 # required: AV1 tracking log dir, AV2 sensor log dir or forecasting CSV
    format: auto                # auto | av1 | av2 | forecasting_csv
    rate: 1.0                   # speed factor; 0 = as fast as possible
    loop: false                 # restart after the end (dataset time jumps back)
    start_offset_s: 0.0         # skip this many seconds from the log start
    duration_s: 0.0             # replay at most this many seconds (0 = to the end)
    sensors: ["all"]            # all, lidar, cameras, ring_cameras, stereo_cameras, <camera name>, poses, labels
    publish_clock: true         # dataset time on /clock
    topic_prefix: /argo
    map_frame: map
    base_frame: base_link
    queue_size: 64              # read-ahead frames
    start_paused: false         # wait for ~/resume or ~/step
    resume_match_timeout_s: 3.0 # ~/resume first waits this long for every graph subscriber to match
    realtime_priority: 0        # SCHED_FIFO priority of the publisher thread (needs CAP_SYS_NICE); 0 = normal
