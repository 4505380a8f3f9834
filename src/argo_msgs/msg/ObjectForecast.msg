unique_identifier_msgs/UUID object_id
string track_id
ObjectClassification[] classification
# K trajectories, most probable first; probabilities sum to 1.
PredictedTrajectory[] trajectories
