# A tracked 3D cuboid (field layout after Autoware's autoware_perception_msgs/TrackedObject).
uint8 ORIENTATION_UNKNOWN = 0
uint8 ORIENTATION_LANE = 1      # snapped to the HD map's lane direction
uint8 ORIENTATION_MOTION = 2    # from the track's velocity
uint8 ORIENTATION_POINTS = 3    # from the segment's point distribution
uint8 ORIENTATION_LABEL = 4     # ground truth annotation

unique_identifier_msgs/UUID object_id
# Human-readable track id (Argoverse track uuid for ground truth, a counter for the tracker).
string track_id
float32 existence_probability
ObjectClassification[] classification
# Centre of the cuboid and its heading (x axis along the length), in header.frame_id.
geometry_msgs/PoseWithCovariance pose
geometry_msgs/TwistWithCovariance twist
# x = length_m, y = width_m, z = height_m
geometry_msgs/Vector3 dimensions
uint32 num_points
uint8 orientation_source
