"""Step 1: the region of interest — points within range that lie on the map's driveable area."""

from __future__ import annotations

import numpy as np

from argo_common.core.typing import NDArrayFloat
from argo_tracker.core.map_access import TrackerMap


def range_mask(points_ego: NDArrayFloat, max_range_m: float) -> np.ndarray:
    """(N,) bool: finite points within ``max_range_m`` (xy) of the egovehicle origin."""
    p = np.asarray(points_ego)
    r2 = p[:, 0] * p[:, 0] + p[:, 1] * p[:, 1]
    return np.isfinite(r2) & np.isfinite(p[:, 2]) & (r2 <= max_range_m * max_range_m)


def roi_mask(points_city: NDArrayFloat, tracker_map: TrackerMap, layer: str = "driveable_area") -> np.ndarray:
    """(N,) bool: city-frame points inside ``layer`` ("driveable_area" or the 5 m dilated "roi")."""
    if len(points_city) == 0:
        return np.zeros(0, dtype=bool)
    return np.asarray(tracker_map.layer_mask(points_city[:, :2], layer), dtype=bool)
