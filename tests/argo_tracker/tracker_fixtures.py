"""Small hand-made inputs shared by the tracker unit tests."""

from __future__ import annotations

import numpy as np

from argo_tracker.core.detection import Detections


def detections_at(xy: list[tuple[float, float]]) -> Detections:
    """One 20-point vehicle detection centred at each (x, y) (0.8 m up, yaw 0, a 3-point footprint)."""
    c = np.array([[x, y, 0.8] for x, y in xy]).reshape(-1, 3)
    return Detections(
        center_m=c,
        points_yaw_rad=np.zeros(len(c)),
        num_points=np.full(len(c), 20, dtype=np.int64),
        points_xy=[np.array([[x, y], [x + 0.5, y], [x, y + 0.5]]) for x, y in xy],
    )
