# One lane segment of an Argoverse HD map, in the map (city) frame.
uint8 TURN_NONE = 0
uint8 TURN_LEFT = 1
uint8 TURN_RIGHT = 2
int64 NO_NEIGHBOR = -1

int64 id
geometry_msgs/Point[] centerline
# Closed outline (first point not repeated); hallucinated from the centerline when the map has none.
geometry_msgs/Point[] polygon
bool is_intersection
uint8 turn_direction
bool has_traffic_control
int64[] predecessors
int64[] successors
int64 left_neighbor_id
int64 right_neighbor_id
