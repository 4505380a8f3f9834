"""AV2 log maps on the real sample logs: lane graph, containment, rasters, sweep ground removal."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from shapely.geometry import Polygon

from argo_common.core.se3 import SE3
from argo_map_server.core import ArgoverseMap, InvalidQueryError, UnknownCityError, UnknownLaneError


def _archive(map_dir: Path) -> dict:
    (path,) = map_dir.glob("log_map_archive_*.json")
    return json.loads(path.read_text())


@pytest.mark.parametrize(
    ("log", "city", "n_lanes"),
    [("7fab2350", "PIT", 183), ("adcf7d18", "PIT", None), ("3b3570b4", "MIA", None)],
)
def test_lane_counts_and_graph_equal_json(av2_maps, av2_log_dirs, log, city, n_lanes) -> None:
    m = av2_maps[log]
    data = _archive(av2_log_dirs[log] / "map")
    assert m.city_names == [city]
    lanes = m.lane_segments()
    assert len(lanes) == len(data["lane_segments"])
    if n_lanes is not None:
        assert len(lanes) == n_lanes
    city = m.city()
    assert len(city.pedestrian_crossings) == len(data["pedestrian_crossings"])
    assert len(city.drivable_area_polygons) == len(data["drivable_areas"])
    for ls in data["lane_segments"].values():
        lid = ls["id"]
        assert m.get_lane_segment_successor_ids(lid) == ls["successors"]
        assert m.get_lane_segment_predecessor_ids(lid) == ls["predecessors"]
        assert m.get_lane_segment_adjacent_ids(lid) == [ls["left_neighbor_id"], ls["right_neighbor_id"]]
        assert m.is_intersection(lid) == ls["is_intersection"]
        assert m.get_semantic_label_of_lane(lid).lane_type == ls["lane_type"]


def test_centerline_is_boundary_midline(av2_maps, av2_log_dirs) -> None:
    m = av2_maps["7fab2350"]
    data = _archive(av2_log_dirs["7fab2350"] / "map")
    ls = next(iter(data["lane_segments"].values()))
    cl = m.get_lane_segment_centerline(ls["id"])
    left = np.array([[p["x"], p["y"], p["z"]] for p in ls["left_lane_boundary"]])
    right = np.array([[p["x"], p["y"], p["z"]] for p in ls["right_lane_boundary"]])
    assert cl.shape == (10, 3)
    np.testing.assert_allclose(cl[0], 0.5 * (left[0] + right[0]), atol=1e-9)
    np.testing.assert_allclose(cl[-1], 0.5 * (left[-1] + right[-1]), atol=1e-9)
    poly = m.get_lane_segment_polygon(ls["id"])
    assert len(poly) == len(left) + len(right)


@pytest.mark.parametrize("log", ["7fab2350", "adcf7d18", "3b3570b4"])
def test_points_inside_lane_polygons_are_found(av2_maps, av2_log_dirs, log) -> None:
    m = av2_maps[log]
    data = _archive(av2_log_dirs[log] / "map")
    rng = np.random.default_rng(0)
    checked = 0
    for ls in list(data["lane_segments"].values())[::5]:
        left = [(p["x"], p["y"]) for p in ls["left_lane_boundary"]]
        right = [(p["x"], p["y"]) for p in ls["right_lane_boundary"]]
        poly = Polygon(left + right[::-1])
        if not poly.is_valid or poly.area < 1.0:
            continue
        minx, miny, maxx, maxy = poly.bounds
        cand = np.column_stack([rng.uniform(minx, maxx, 200), rng.uniform(miny, maxy, 200)])
        inside = [p for p in cand if poly.contains(shapely_point(p))][:5]
        for x, y in inside:
            assert ls["id"] in m.get_lane_segments_containing_xy(x, y)
            checked += 1
    assert checked > 50
    # batched form agrees with the single-point form
    c = next(iter(m.lane_segments().values())).centerline[1, :2]
    pts = np.array([c, [0.0, 0.0], [np.nan, 1.0]])
    idx, ids = m.get_lane_ids_containing_points(pts)
    assert set(ids[idx == 0].tolist()) == set(m.get_lane_segments_containing_xy(*c)) != set()
    assert not np.isin(idx, [1, 2]).any()


def shapely_point(p):
    from shapely.geometry import Point

    return Point(float(p[0]), float(p[1]))


@pytest.mark.parametrize("log", ["7fab2350", "adcf7d18", "3b3570b4"])
def test_ground_height_equals_raster_at_cells(av2_maps, av2_log_dirs, log) -> None:
    map_dir = av2_log_dirs[log] / "map"
    (npy,) = map_dir.glob("*_ground_height_surface____*.npy")
    (sim_json,) = map_dir.glob("*___img_Sim2_city.json")
    raster = np.load(npy).astype(np.float32)
    sim = json.loads(sim_json.read_text())
    R = np.array(sim["R"]).reshape(2, 2)
    t = np.array(sim["t"])
    s = float(sim["s"])
    rng = np.random.default_rng(1)
    rows = rng.integers(0, raster.shape[0], 500)
    cols = rng.integers(0, raster.shape[1], 500)
    # city point at the centre of cell (col, row): img = s (R city + t)  =>  city = R^T (img / s - t)
    img = np.column_stack([cols + 0.5, rows + 0.5])
    city = (img / s - t) @ R
    h = av2_maps[log].get_ground_height_at_xy(city)
    np.testing.assert_array_equal(h, raster[rows, cols].astype(np.float64))
    assert np.isnan(av2_maps[log].get_ground_height_at_xy(np.array([[-1e6, -1e6], [np.nan, 0.0]]))).all()


def _sweep_city(log_dir: Path, ts: int) -> tuple[np.ndarray, np.ndarray]:
    sweep = pd.read_feather(log_dir / "sensors" / "lidar" / f"{ts}.feather")
    ego = sweep[["x", "y", "z"]].to_numpy().astype(np.float64)
    poses = pd.read_feather(log_dir / "city_SE3_egovehicle.feather")
    row = poses[poses["timestamp_ns"] == ts].iloc[0]
    city_SE3_ego = SE3.from_quat_wxyz(
        row[["qw", "qx", "qy", "qz"]].to_numpy(float), row[["tx_m", "ty_m", "tz_m"]].to_numpy(float)
    )
    return ego, city_SE3_ego.transform_points(ego)


def test_ground_removal_keeps_non_ground_returns_of_real_sweep(av2_maps, av2_log_dirs) -> None:
    log_dir = av2_log_dirs["7fab2350"]
    m = av2_maps["7fab2350"]
    ego, city = _sweep_city(log_dir, 315966265259836000)
    assert len(city) == 99229
    ground = m.get_ground_points_boolean(city)
    # returns well above the road (> 1 m in the ego frame, within 30 m) are kept
    high = (ego[:, 2] > 1.0) & (np.linalg.norm(ego[:, :2], axis=1) < 30)
    assert high.sum() > 10000
    assert (~ground[high]).mean() > 0.995
    # returns inside annotated cuboids, above their bottom 0.5 m, are kept (objects, not road)
    ann = pd.read_feather(log_dir / "annotations.feather")
    ann = ann[ann["timestamp_ns"] == 315966265259836000]
    in_obj = np.zeros(len(ego), dtype=bool)
    for _, a in ann.iterrows():
        box = SE3.from_quat_wxyz(
            a[["qw", "qx", "qy", "qz"]].to_numpy(float), a[["tx_m", "ty_m", "tz_m"]].to_numpy(float)
        )
        local = box.inverse().transform_points(ego)
        half = np.array([a["length_m"], a["width_m"], a["height_m"]]) / 2
        in_obj |= (np.abs(local) <= half).all(axis=1) & (local[:, 2] > -half[2] + 0.5)
    assert in_obj.sum() > 1000
    assert (~ground[in_obj]).mean() > 0.98
    # the road next to the car is ground: the ego frame sits on the rear axle, so the road
    # 3-10 m away returns at z_ego in [-0.5, -0.2] m (the densest band of the sweep there)
    dist = np.linalg.norm(ego[:, :2], axis=1)
    road = (ego[:, 2] > -0.5) & (ego[:, 2] < -0.2) & (dist > 3) & (dist < 10)
    assert road.sum() > 100
    assert ground[road].mean() > 0.9
    kept = m.remove_ground_surface(city)
    assert len(kept) == int((~ground).sum())


def test_driveable_and_non_ground_count_matches_av2_reference(av2_maps, av2_log_dirs) -> None:
    """av2-api 0.3.6 keeps 10,009 of the 99,229 points (DRIVABLE_AREA mask & ~ground).

    The driveable raster is rasterised exactly as av2 does; only points within float32 precision
    (~0.1 mm) of a cell edge may differ, so the count agrees to a handful of points (target: 2 %).
    """
    _, city = _sweep_city(av2_log_dirs["7fab2350"], 315966265259836000)
    m = av2_maps["7fab2350"]
    da = m.get_raster_layer_points_boolean(city, "driveable_area")
    keep = da & ~m.get_ground_points_boolean(city)
    assert abs(int(keep.sum()) - 10009) <= 10
    roi = m.get_raster_layer_points_boolean(city, "roi")
    assert roi.sum() > da.sum()
    assert (roi | ~da).all()  # ROI contains the driveable area
    np.testing.assert_array_equal(m.remove_non_driveable_area_points(city), city[da])


def test_lane_queries_and_errors(av2_maps) -> None:
    m = av2_maps["7fab2350"]
    lid = 38109167
    cl = m.get_lane_segment_centerline(lid)
    mid = cl[len(cl) // 2, :2]
    assert lid in m.get_lane_ids_in_xy_bbox(mid[0], mid[1], 1.0)
    near_id, _near_cl, conf = m.get_nearest_centerline(mid)
    assert near_id == lid or lid in m.get_lane_segments_containing_xy(*mid)
    assert 0.9 < conf <= 1.0
    d, _c = m.get_lane_direction(mid)
    assert d.shape == (2,) and abs(np.linalg.norm(d) - 1) < 1e-9
    seg = cl[len(cl) // 2 + 1, :2] - cl[len(cl) // 2, :2]
    assert np.dot(d, seg / np.linalg.norm(seg)) > 0.95
    # av2-api spellings
    assert {ls.id for ls in m.get_nearby_lane_segments(mid, 1.0)} == set(
        m.get_lane_ids_in_xy_bbox(mid[0], mid[1], 1.0)
    )
    xyz = m.append_height_to_2d_city_pt_cloud(mid[None, :])
    assert xyz.shape == (1, 3) and xyz[0, 2] == m.get_ground_height_at_xy(mid[None, :])[0]
    assert m.get_lane_segment_left_neighbor_id(lid) == m.get_lane_segment_adjacent_ids(lid)[0]
    assert m.get_lane_segment_right_neighbor_id(lid) == m.get_lane_segment_adjacent_ids(lid)[1]
    with pytest.raises(UnknownLaneError, match="123"):
        m.get_lane_segment_successor_ids(123)
    with pytest.raises(UnknownCityError, match="MIA"):
        m.get_ground_height_at_xy(np.zeros((1, 2)), city_name="MIA")
    with pytest.raises(InvalidQueryError):
        m.get_ground_height_at_xy(np.zeros((4, 5)))
    with pytest.raises(InvalidQueryError):
        m.get_ground_points_boolean(np.zeros((4, 2)))


def test_load_detects_log_dir_and_json(av2_log_dirs) -> None:
    log = av2_log_dirs["adcf7d18"]
    m1 = ArgoverseMap.load(log)
    (js,) = (log / "map").glob("log_map_archive_*.json")
    m2 = ArgoverseMap.load(js)
    assert m1.city_names == m2.city_names == ["PIT"]
    assert len(m1.lane_segments()) == len(m2.lane_segments())


def test_forecasting_scenario_map_takes_city_from_parquet(argoverse_data: Path) -> None:
    scenario = argoverse_data / "av2" / "forecasting" / "0a1e6f0a-1817-4a98-b02e-db8c9327d151"
    m = ArgoverseMap.load(scenario)
    assert m.city_names == ["ATX"]  # the scenario's city column says "austin"
    data = _archive(scenario)
    assert len(m.lane_segments()) == len(data["lane_segments"])
    assert not m.has_ground_height()
    df = pd.read_parquet(scenario / "scenario_0a1e6f0a-1817-4a98-b02e-db8c9327d151.parquet")
    focal = df[df["track_id"] == df["focal_track_id"].iloc[0]].sort_values("timestep")
    xy = focal[["position_x", "position_y"]].to_numpy()
    # the focal agent drives on the map: its positions are in the driveable area and near lanes
    assert m.get_raster_layer_points_boolean(xy, "driveable_area").mean() > 0.9
    assert len(m.get_candidate_centerlines_for_traj(xy[:50])) >= 1
