# A polyline through the lane graph: the lane ids it follows and its points (map frame).
int64[] lane_ids
geometry_msgs/Point[] points
