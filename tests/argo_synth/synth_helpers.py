"""Small scenes the argo_synth tests build themselves (no Argoverse data needed)."""

from __future__ import annotations

import numpy as np
import shapely

from argo_common.core.se3 import SE3
from argo_synth.core.mapview import PolygonMapView
from argo_synth.core.raycast import Cuboids
from argo_synth.core.scene import Frame, Scenario, yaw_pose


def slope_height(xy: np.ndarray) -> np.ndarray:
    """Gentle analytic ground: 1 % grade along x plus a 0.3 m swell along y."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    return 0.01 * xy[:, 0] + 0.3 * np.sin(xy[:, 1] / 25.0)


def straight_road_map() -> PolygonMapView:
    """A 14 m wide road along x (y in [-7, 7]) from x = -300 to 300, on ``slope_height`` ground."""
    road = shapely.box(-300.0, -7.0, 300.0, 7.0)
    lanes = [np.array([[-300.0, y], [300.0, y]]) for y in (-3.5, 0.0, 3.5)]
    return PolygonMapView("TST", road, slope_height, lanes)


def toy_scenario(num_frames: int = 4) -> Scenario:
    """Ego driving +x at 10 m/s, a car ahead in the next lane, a pedestrian on the kerb."""
    view = straight_road_map()
    frames = []
    for k in range(num_frames):
        x = 1.0 * k
        ego = yaw_pose(np.array([x, 0.0, slope_height(np.array([[x, 0.0]]))[0] + 0.33]), 0.0)
        car_xy = np.array([[x + 15.0, 3.5], [x - 5.0 + 0.5 * k, 5.5]])
        size = np.array([[4.5, 1.9, 1.6], [0.6, 0.6, 1.7]])
        z = slope_height(car_xy) + 0.5 * size[:, 2]
        boxes = Cuboids.from_yaw(np.c_[car_xy, z], np.array([0.0, np.pi / 2]), size)
        frames.append(
            Frame(1_000_000_000 + k * 100_000_000, ego, ("car-1", "ped-1"), ("VEHICLE", "PEDESTRIAN"), boxes)
        )
    return Scenario("toy", "test", "TST", "tests/argo_synth/conftest.py", view, frames)


IDENTITY = SE3()
