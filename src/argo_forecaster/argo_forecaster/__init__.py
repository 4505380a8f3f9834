"""The Argoverse paper's motion-forecasting baselines as a ROS 2 node, with training and the paper's forecasting evaluation."""
