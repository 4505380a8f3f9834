"""AV1 map dir (XML + npy rasters) from a fixture written in the exact argoverse-api format."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from argo_map_server.core import ArgoverseMap, MapFormatError

# lane_id, node ids, tags; covers every tag of the format (and several predecessor/successor tags)
_WAYS = [
    (9604854, [0, 1, 2], "False", "NONE", "False", "None", "9604855", [], [9604856, 9604857]),
    (9604855, [3, 4, 5], "True", "LEFT", "True", "9604854", "None", [9604858], []),
    (9604856, [2, 6, 7], "False", "RIGHT", "True", "None", "None", [9604854], []),
    (9604857, [2, 8], "True", "NONE", "False", "None", "None", [9604854], []),
    (9604858, [9, 3], "False", "NONE", "False", "None", "None", [], [9604855]),
]
_NODES = {
    0: (10.0, 20.0, 1.0),
    1: (20.0, 20.0, 1.1),
    2: (30.0, 20.0, 1.2),
    3: (10.0, 23.9, 1.0),
    4: (20.0, 23.9, 1.1),
    5: (30.0, 23.9, 1.2),
    6: (40.0, 15.0, 1.3),
    7: (45.0, 5.0, 1.4),
    8: (40.0, 20.0, 1.3),
    9: (0.0, 23.9, 0.9),
}


def write_av1_city(map_dir: Path, city: str, city_id: int, shift: float = 0.0) -> None:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<OSM>"]
    for nid, (x, y, h) in _NODES.items():
        lines.append(f'  <node id="{nid}" x="{x + shift}" y="{y}" height="{h}" />')
    for lane_id, nds, tc, turn, inter, left, right, preds, succs in _WAYS:
        lines.append(f'  <way lane_id="{lane_id}">')
        lines.append(f'    <tag k="has_traffic_control" v="{tc}" />')
        lines.append(f'    <tag k="turn_direction" v="{turn}" />')
        lines.append(f'    <tag k="is_intersection" v="{inter}" />')
        lines.append(f'    <tag k="l_neighbor_id" v="{left}" />')
        lines.append(f'    <tag k="r_neighbor_id" v="{right}" />')
        lines.extend(f'    <nd ref="{n}" />' for n in nds)
        lines.extend(f'    <tag k="predecessor" v="{p}" />' for p in preds)
        lines.extend(f'    <tag k="successor" v="{s}" />' for s in succs)
        lines.append("  </way>")
    lines.append("</OSM>")
    (map_dir / f"pruned_argoverse_{city}_{city_id}_vector_map.xml").write_text("\n".join(lines))
    # 1 m rasters: image = R @ round(city) + t with a 90° rotation and an offset
    h, w = 80, 120
    yy, xx = np.mgrid[0:h, 0:w]
    ground = (0.01 * xx + 0.1 * yy).astype(np.float64)
    ground[0, 0] = np.nan
    da = np.zeros((h, w), dtype=np.uint8)
    da[10:40, 20:60] = 1
    se2 = np.array([[0.0, -1.0, 70.0], [1.0, 0.0, 5.0], [0.0, 0.0, 1.0]])
    np.save(map_dir / f"{city}_{city_id}_ground_height_mat_2019_05_28.npy", ground)
    np.save(map_dir / f"{city}_{city_id}_driveable_area_mat_2019_05_28.npy", da)
    np.save(map_dir / f"{city}_{city_id}_npyimage_to_city_se2_2019_05_28.npy", se2)
    (map_dir / f"{city}_{city_id}_tableidx_to_laneid_map.json").write_text(
        json.dumps({str(i): w[0] for i, w in enumerate(_WAYS)})
    )


@pytest.fixture
def av1_dir(tmp_path: Path) -> Path:
    write_av1_city(tmp_path, "PIT", 10314)
    write_av1_city(tmp_path, "MIA", 10316, shift=0.0)
    return tmp_path


def test_every_tag_is_parsed(av1_dir: Path) -> None:
    m = ArgoverseMap.load(av1_dir)
    assert sorted(m.city_names) == ["MIA", "PIT"]
    for city in ("PIT", "MIA"):
        lanes = m.lane_segments(city_name=city)
        assert sorted(lanes) == sorted(w[0] for w in _WAYS)
        for lane_id, nds, tc, turn, inter, left, right, preds, succs in _WAYS:
            ls = lanes[lane_id]
            assert ls.has_traffic_control is (tc == "True")
            assert ls.turn_direction == turn
            assert ls.is_intersection is (inter == "True")
            assert ls.l_neighbor_id == (None if left == "None" else int(left))
            assert ls.r_neighbor_id == (None if right == "None" else int(right))
            assert ls.predecessors == preds
            assert ls.successors == succs
            np.testing.assert_array_equal(ls.centerline, np.array([_NODES[n] for n in nds]))
    label = m.get_semantic_label_of_lane(9604855, city_name="PIT")
    assert (label.is_intersection, label.turn_direction, label.has_traffic_control) == (True, "LEFT", True)
    assert m.get_lane_segment_adjacent_ids(9604854, city_name="MIA") == [None, 9604855]
    assert m.lane_turn_direction(9604856, city_name="PIT") == "RIGHT"
    assert not m.lane_has_traffic_control_measure(9604856, city_name="PIT")
    assert m.lane_is_in_intersection(9604856, city_name="PIT")
    # polygons are hallucinated with the paper's lane width of the city (PIT 3.97 m)
    poly = m.get_lane_segment_polygon(9604854, city_name="PIT")
    assert np.linalg.norm(poly[0] - poly[-1]) == pytest.approx(3.97)
    assert 9604854 in m.get_lane_segments_containing_xy(15.0, 21.0, city_name="PIT")
    assert m.get_lane_segments_containing_xy(15.0, 30.0, city_name="PIT") == []


def test_raster_se2_is_honoured(av1_dir: Path) -> None:
    m = ArgoverseMap.load(av1_dir)
    gh = np.load(av1_dir / "PIT_10314_ground_height_mat_2019_05_28.npy")
    da = np.load(av1_dir / "PIT_10314_driveable_area_mat_2019_05_28.npy")
    se2 = np.load(av1_dir / "PIT_10314_npyimage_to_city_se2_2019_05_28.npy")
    rng = np.random.default_rng(0)
    city = rng.uniform([-20, -80], [90, 10], size=(2000, 2))
    img = np.round(city) @ se2[:2, :2].T + se2[:2, 2]
    ix, iy = img[:, 0].astype(int), img[:, 1].astype(int)
    inside = (ix >= 0) & (ix < gh.shape[1]) & (iy >= 0) & (iy < gh.shape[0])
    assert 200 < inside.sum() < 1900
    want_h = np.full(len(city), np.nan)
    want_h[inside] = gh[iy[inside], ix[inside]]
    got_h = m.get_ground_height_at_xy(city, city_name="PIT")
    np.testing.assert_allclose(got_h, want_h, equal_nan=True, atol=1e-6)
    want_da = np.zeros(len(city), dtype=bool)
    want_da[inside] = da[iy[inside], ix[inside]] == 1
    np.testing.assert_array_equal(
        m.get_raster_layer_points_boolean(city, "driveable_area", city_name="PIT"), want_da
    )
    # the ROI is the driveable area dilated by 5 cells of 1 m
    roi = m.get_raster_layer_points_boolean(city, "roi", city_name="PIT")
    assert (roi | ~want_da).all() and roi.sum() > want_da.sum()
    # ground classification: |z - h| <= 0.3 or below the surface
    xyz = np.column_stack([city[inside][:3], want_h[inside][:3] + np.array([0.29, -2.0, 0.31])])
    np.testing.assert_array_equal(m.get_ground_points_boolean(xyz, city_name="PIT"), [True, True, False])


def test_bad_xml_is_reported_with_file_and_reason(tmp_path: Path) -> None:
    write_av1_city(tmp_path, "PIT", 10314)
    xml = tmp_path / "pruned_argoverse_PIT_10314_vector_map.xml"
    xml.write_text(
        xml.read_text().replace('k="is_intersection" v="False"', 'k="is_intersection" v="maybe"', 1)
    )
    with pytest.raises(MapFormatError, match=r"pruned_argoverse_PIT_10314_vector_map\.xml.*is_intersection"):
        ArgoverseMap.load(tmp_path)
    write_av1_city(tmp_path, "PIT", 10314)
    xml.write_text(xml.read_text().replace('<nd ref="8" />', '<nd ref="99" />'))
    with pytest.raises(MapFormatError, match="99"):
        ArgoverseMap.load(tmp_path)
    xml.write_text("<OSM><way")
    with pytest.raises(MapFormatError, match="XML"):
        ArgoverseMap.load(tmp_path)


def test_entity_expansion_is_refused(tmp_path: Path) -> None:
    """defusedxml: a billion-laughs file is rejected, not expanded."""
    write_av1_city(tmp_path, "PIT", 10314)
    xml = tmp_path / "pruned_argoverse_PIT_10314_vector_map.xml"
    xml.write_text('<?xml version="1.0"?><!DOCTYPE OSM [<!ENTITY a "aaaa">]><OSM>&a;</OSM>')
    with pytest.raises(MapFormatError, match=r"unsafe XML.*(?i:entit)"):
        ArgoverseMap.load(tmp_path)
