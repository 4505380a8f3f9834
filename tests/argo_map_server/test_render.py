"""BEV renders of the real AV2 map: pixels land where the map says."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from argo_map_server.core import ArgoverseMap, InvalidQueryError
from argo_map_server.core.render import (
    COLOR_BACKGROUND,
    COLOR_DRIVEABLE,
    BevGrid,
    lane_color,
)


def test_cv2_render_places_lanes_and_driveable_area(av2_maps) -> None:
    m: ArgoverseMap = av2_maps["7fab2350"]
    lid = 38109167
    cl = m.get_lane_segment_centerline(lid)[:, :2]
    center = cl[len(cl) // 2]
    img = m.render_local_map_bev_cv2(center, size_m=60.0, resolution_m=0.25)
    assert img.shape == (240, 240, 3) and img.dtype == np.uint8
    grid = BevGrid.around(center, 60.0, 0.25)
    # the centre pixel lies on the lane's centerline: drawn in its attribute colour
    color = np.array(lane_color(m.city(), lid))
    px = grid.to_pixels(cl)
    inside = (px >= 0).all(axis=1) & (px < 240).all(axis=1)
    hits = [np.abs(img[int(r), int(c)].astype(int) - color).sum() < 60 for c, r in px[inside]]
    assert np.mean(hits) > 0.6  # antialiasing and crossing lanes cover some vertices
    # a driveable pixel far from any lane polygon shows the driveable colour; off-map is background
    city_pts = grid.pixel_centers_city()
    da = m.get_raster_layer_points_boolean(city_pts, "driveable_area").reshape(240, 240)
    idx, _ = m.get_lane_ids_containing_points(city_pts)
    in_lane = np.zeros(len(city_pts), dtype=bool)
    in_lane[idx] = True
    # antialiased polygon edges blend the pixels next to a lane: keep 2 px away from lanes
    in_lane = cv2.dilate(in_lane.reshape(240, 240).astype(np.uint8), np.ones((5, 5), np.uint8)) == 1
    only_da = da & ~in_lane
    only_bg = ~da & ~in_lane
    assert only_da.sum() > 100 and only_bg.sum() > 100
    # away from drawn lines (which may pass over any pixel) most pixels show exactly their layer colour
    assert (img[only_da] == COLOR_DRIVEABLE).all(axis=1).mean() > 0.95
    assert (img[only_bg] == COLOR_BACKGROUND).all(axis=1).mean() > 0.95


def test_mpl_render_draws_every_local_lane(av2_maps) -> None:
    m: ArgoverseMap = av2_maps["7fab2350"]
    center = m.get_lane_segment_centerline(38109167)[0, :2]
    ax = m.render_local_map_bev_mpl(center, size_m=50.0)
    x0, x1 = ax.get_xlim()
    assert x1 - x0 == pytest.approx(50.0, abs=0.5)
    n_lanes = len(m.get_lane_ids_in_xy_bbox(center[0], center[1], 25.0))
    polys, lines = ax.collections[0], ax.collections[1]
    assert len(polys.get_paths()) == n_lanes == len(lines.get_segments())
    import matplotlib.pyplot as plt

    plt.close(ax.figure)


def test_bad_render_requests(av2_maps) -> None:
    m: ArgoverseMap = av2_maps["7fab2350"]
    with pytest.raises(InvalidQueryError, match="exceeds"):
        m.render_local_map_bev_cv2(np.array([0.0, 0.0]), size_m=10000.0, resolution_m=0.1)
    with pytest.raises(InvalidQueryError, match="finite"):
        m.render_local_map_bev_cv2(np.array([np.nan, 0.0]))
    blank = m.render_local_map_bev_cv2(np.array([-1e6, -1e6]), size_m=20.0, resolution_m=1.0)
    assert (blank == COLOR_BACKGROUND).all()
