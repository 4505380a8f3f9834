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


def roi_mask(
    points_city: NDArrayFloat, tracker_map: TrackerMap, layer: str = "driveable_area"
) -> tuple[np.ndarray, np.ndarray]:
    """(keep (N,), on_driveable (N,)) for city-frame points.

    ``layer`` "driveable_area" keeps the driveable points; "roi" and "segment" keep the points of
    the 5 m dilated ROI ("segment" then filters whole segments, see ``segments_on_driveable``).
    """
    if len(points_city) == 0:
        return np.zeros(0, dtype=bool), np.zeros(0, dtype=bool)
    drive, roi = tracker_map.layer_masks(points_city[:, :2])
    drive = np.asarray(drive, dtype=bool)
    return (drive if layer == "driveable_area" else np.asarray(roi, dtype=bool)), drive


def segments_on_driveable(labels: np.ndarray, on_driveable: np.ndarray, min_fraction: float) -> np.ndarray:
    """Relabel to -1 the segments with less than ``min_fraction`` of their points on the driveable area."""
    sel = labels >= 0
    if not np.any(sel):
        return labels
    n = int(labels.max()) + 1
    total = np.bincount(labels[sel], minlength=n)
    on = np.bincount(labels[sel], weights=on_driveable[sel].astype(np.float64), minlength=n)
    ok = on >= min_fraction * np.maximum(total, 1)
    return np.where(sel & ~ok[np.maximum(labels, 0)], -1, labels)
