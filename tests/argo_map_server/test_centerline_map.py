"""Real AV1 full-city centerline maps (MIA 12,574 lanes, PIT 4,952): inferred topology and queries."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from argo_map_server.core import ArgoverseMap, MapFormatError, TopologyConfig, to_curvilinear


def test_loads_all_cities_of_a_directory(centerline_map: ArgoverseMap) -> None:
    assert sorted(centerline_map.city_names) == ["MIA", "PIT"]
    assert len(centerline_map.lane_segments(city_name="MIA")) == 12574
    assert len(centerline_map.lane_segments(city_name="PIT")) == 4952
    assert not centerline_map.has_topology(city_name="MIA")
    assert not centerline_map.has_ground_height(city_name="PIT")


@pytest.mark.parametrize("city", ["MIA", "PIT"])
def test_inferred_topology_is_sane(centerline_map: ArgoverseMap, city: str) -> None:
    lanes = centerline_map.lane_segments(city_name=city)
    with_succ = [ls for ls in lanes.values() if ls.successors]
    assert len(with_succ) / len(lanes) > 0.9  # most lanes continue somewhere
    for ls in lanes.values():
        assert ls.id not in ls.successors and ls.id not in ls.predecessors  # no self loops
        assert ls.l_neighbor_id != ls.id and ls.r_neighbor_id != ls.id
        for s in ls.successors:
            # a successor starts where the lane ends, and lists the lane as its predecessor
            assert np.linalg.norm(lanes[s].centerline[0] - ls.centerline[-1]) <= 0.1
            assert ls.id in lanes[s].predecessors
    # neighbours run alongside, about one lane width apart, in the same direction
    width = centerline_map.city(city).lane_width_m
    pairs = [(ls, lanes[ls.l_neighbor_id]) for ls in lanes.values() if ls.l_neighbor_id is not None]
    assert len(pairs) > 0.15 * len(lanes)
    for ls, nb in pairs[:300]:
        k = (len(ls.centerline) - 1) // 2
        mid = ls.centerline[k : k + 2].mean(axis=0)
        tangent = ls.centerline[k + 1] - ls.centerline[k]
        foot = _nearest_point(nb.centerline, mid)
        rel = foot - mid
        assert 0.5 * width <= np.linalg.norm(rel) <= 1.5 * width
        assert tangent[0] * rel[1] - tangent[1] * rel[0] > 0  # on the left of the direction of travel
    # hallucinated polygons are as wide as the paper's average lane
    ls = next(iter(lanes.values()))
    poly = ls.polygon
    assert np.isclose(np.linalg.norm(poly[0] - poly[-1]), width, rtol=1e-6)


def _nearest_point(polyline: np.ndarray, p: np.ndarray) -> np.ndarray:
    a, b = polyline[:-1], polyline[1:]
    d = b - a
    t = np.clip(((p - a) * d).sum(1) / np.maximum((d * d).sum(1), 1e-12), 0, 1)
    foot = a + t[:, None] * d
    return foot[np.argmin(((foot - p) ** 2).sum(1))]


@pytest.mark.parametrize("city", ["MIA", "PIT"])
def test_nearest_centerline_of_points_on_a_lane_is_that_lane(centerline_map: ArgoverseMap, city: str) -> None:
    cm = centerline_map.city(city)
    rng = np.random.default_rng(3)
    ids = rng.choice(cm.lane_ids, 300, replace=False)
    pts = []
    for lid in ids:
        cl = cm.lane_segments[int(lid)].centerline
        k = rng.integers(0, len(cl) - 1)
        t = rng.uniform(0.2, 0.8)
        pts.append(cl[k] + t * (cl[k + 1] - cl[k]))
    pts = np.array(pts)
    nearest = centerline_map.get_nearest_lane_ids(pts, city_name=city)
    # overlapping lanes (e.g. a merge sharing a stretch) may tie at distance 0: then the other
    # lane must pass through the point too
    for lid, got, p in zip(ids, nearest, pts, strict=True):
        if got != lid:
            d, _ = cm.distance_to_lanes(p[None, :], np.array([cm.row(int(got))]))
            assert d[0] < 1e-6
    assert (nearest == ids).mean() > 0.95
    _lane_id, cl, conf = centerline_map.get_nearest_centerline(pts[0], city_name=city)
    assert conf > 0.999 and cl.shape[1] == 2
    dirs, conf = centerline_map.get_lane_direction(pts, city_name=city)
    assert np.allclose(np.linalg.norm(dirs, axis=1), 1.0)
    assert (conf > 0.99).all()


def test_curvilinear_round_trip_on_real_lanes(centerline_map: ArgoverseMap) -> None:
    cm = centerline_map.city("MIA")
    rng = np.random.default_rng(4)
    worst = 0.0
    for lid in rng.choice(cm.lane_ids, 200, replace=False):
        cl = cm.lane_segments[int(lid)].centerline
        poly_pts = cl[rng.integers(0, len(cl), 20)] + rng.uniform(-1.9, 1.9, (20, 2))
        a, o = to_curvilinear(poly_pts, cl)
        from argo_map_server.core import from_curvilinear

        back = from_curvilinear(a, o, cl)
        worst = max(worst, float(np.abs(back - poly_pts).max()))
    assert worst < 0.01


def test_driveable_area_is_union_of_hallucinated_polygons(centerline_map: ArgoverseMap) -> None:
    cm = centerline_map.city("PIT")
    cl = next(iter(cm.lane_segments.values())).centerline
    on_lane = cl[len(cl) // 2]
    n = np.array([-(cl[-1] - cl[0])[1], (cl[-1] - cl[0])[0]])
    n /= np.linalg.norm(n)
    inside = centerline_map.get_raster_layer_points_boolean(
        on_lane[None, :], "driveable_area", city_name="PIT"
    )
    assert inside.all()
    far = centerline_map.get_raster_layer_points_boolean(np.array([[-1e5, -1e5]]), "roi", city_name="PIT")
    assert not far.any()
    # the ground height of a centerline map is unknown, and reported as NaN / never ground
    assert np.isnan(centerline_map.get_ground_height_at_xy(on_lane[None, :], city_name="PIT")).all()
    xyz = np.array([[*on_lane, -5.0]])
    assert not centerline_map.get_ground_points_boolean(xyz, city_name="PIT").any()


def test_single_npz_file_and_bad_files(centerline_dir: Path, tmp_path: Path) -> None:
    m = ArgoverseMap.load(
        centerline_dir / "PIT_lane_centerlines.npz", topology=TopologyConfig(endpoint_tolerance_m=0.01)
    )
    assert m.city_names == ["PIT"]
    assert m.get_lane_segment_centerline(next(iter(m.lane_segments()))).shape[1] == 2
    bad = tmp_path / "XYZ_lane_centerlines.npz"
    np.savez(bad, lane_ids=np.array([1, 2]), offsets=np.array([0, 2, 3]), points=np.zeros((3, 2)))
    with pytest.raises(MapFormatError, match=r"XYZ_lane_centerlines\.npz.*at least 2"):
        ArgoverseMap.load(bad)
    np.savez(bad, lane_ids=np.array([1]), points=np.zeros((3, 2)))
    with pytest.raises(MapFormatError, match="offsets"):
        ArgoverseMap.load(bad)
    with pytest.raises(MapFormatError, match="no Argoverse map"):
        ArgoverseMap.load(
            tmp_path / "nothing_here" if (tmp_path / "nothing_here").mkdir() is None else tmp_path
        )


@pytest.mark.parametrize("log", ["7fab2350", "3b3570b4"])
def test_inferred_topology_matches_av2_ground_truth(av2_maps, tmp_path: Path, log: str) -> None:
    """Strip an AV2 log map to its centerlines (the npz format), infer, compare with the JSON graph."""
    truth = av2_maps[log].city()
    lanes = truth.lane_segments
    ids = np.array(list(lanes))
    cls = [lanes[i].centerline[:, :2] for i in ids]
    path = tmp_path / f"{truth.city_name}_lane_centerlines.npz"
    np.savez(
        path,
        lane_ids=ids,
        offsets=np.concatenate([[0], np.cumsum([len(c) for c in cls])]),
        points=np.concatenate(cls),
    )
    inferred = ArgoverseMap.load(path).lane_segments()
    tp = fp = fn = 0
    for i in ids:
        want = {s for s in lanes[i].successors if s in lanes}
        got = set(inferred[i].successors)
        tp, fp, fn = tp + len(want & got), fp + len(got - want), fn + len(want - got)
    assert tp / (tp + fp) >= 0.98 and tp / (tp + fn) >= 0.98

    def same_direction(a: int, b: int) -> bool:
        da = lanes[a].centerline[-1, :2] - lanes[a].centerline[0, :2]
        db = lanes[b].centerline[-1, :2] - lanes[b].centerline[0, :2]
        return float(np.dot(da, db)) > 0

    hit = miss = wrong = 0
    for i in ids:
        for want, got in (
            (lanes[i].l_neighbor_id, inferred[i].l_neighbor_id),
            (lanes[i].r_neighbor_id, inferred[i].r_neighbor_id),
        ):
            want = want if want in lanes else None
            if want is not None and same_direction(i, want):  # only same-direction neighbours are inferred
                hit += got == want
                miss += got != want
            if got is not None and got != want:
                wrong += 1
    assert hit / (hit + miss) >= 0.85
    assert hit / (hit + wrong) >= 0.6  # AV2 leaves many lanes in intersections without neighbours
