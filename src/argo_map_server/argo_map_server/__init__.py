"""Argoverse HD maps (lane graph, driveable area, ground height) as a Python API and as ROS 2 services."""
