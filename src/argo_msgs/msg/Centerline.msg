# A polyline through the lane graph: the lane ids it follows and its vertices (map frame, m).
# Flat coordinate arrays, not geometry_msgs/Point[]: a batched candidate answer holds thousands
# of vertices, and per-point messages cost ~100x more to build, serialise and read.
int64[] lane_ids
float64[] x
float64[] y
