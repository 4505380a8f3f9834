"""ROS-free core of argo_bringup: node specs, the process launcher, parameter files."""
