"""The Argoverse paper's map-aided LiDAR 3D tracker as a ROS 2 node, with the paper's tracking evaluation."""
