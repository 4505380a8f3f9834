# One forecast mode: poses at header.stamp + (i + 1) * time_step, i = 0..len(path)-1.
geometry_msgs/Pose[] path
builtin_interfaces/Duration time_step
float32 probability
