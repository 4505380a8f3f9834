"""ROS-free core of argo_map_server (no rclpy, no *_msgs imports).

``ArgoverseMap.load(path)`` reads AV1 map dirs, AV2 log map dirs and centerline-only npz maps.
"""

from .candidates import CandidateSearchConfig
from .centerline_map import TopologyConfig
from .city_map import CityMap, LocalRasters
from .curvilinear import CurvilinearFrame, from_curvilinear, to_curvilinear
from .errors import (
    InvalidQueryError,
    MapError,
    MapFormatError,
    MissingLayerError,
    UnknownCityError,
    UnknownLaneError,
)
from .lane_segment import LaneSegment, LaneSemanticLabel
from .map_api import ArgoverseMap

__all__ = [
    "ArgoverseMap",
    "CandidateSearchConfig",
    "CityMap",
    "CurvilinearFrame",
    "InvalidQueryError",
    "LaneSegment",
    "LaneSemanticLabel",
    "LocalRasters",
    "MapError",
    "MapFormatError",
    "MissingLayerError",
    "TopologyConfig",
    "UnknownCityError",
    "UnknownLaneError",
    "from_curvilinear",
    "to_curvilinear",
]
