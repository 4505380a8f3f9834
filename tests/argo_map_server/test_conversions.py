"""Core <-> ROS message conversions (messages built in-process, no DDS)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

from std_msgs.msg import Header

from argo_map_server import conversions as conv
from argo_map_server.core import ArgoverseMap, CityMap, LaneSegment
from argo_map_server.core.polyline import hallucinate_polygon
from argo_map_server.core.raster import RasterLayer
from argo_msgs.msg import LaneSegment as LaneSegmentMsg


def _city() -> CityMap:
    def lane(lid: int, y: float, **kw) -> LaneSegment:
        cl = np.array([[0.0, y], [10.0, y], [20.0, y]])
        return LaneSegment(lid, cl, hallucinate_polygon(cl, 3.9), **kw)

    lanes = {
        1: lane(1, 0.0, successors=[2], r_neighbor_id=None, l_neighbor_id=2),
        2: lane(2, 3.9, is_intersection=True, predecessors=[1]),
        3: lane(3, 7.8, turn_direction="LEFT", has_traffic_control=True),
        4: lane(4, 11.7, turn_direction="RIGHT"),
    }
    mask = np.zeros((40, 60), dtype=np.uint8)
    mask[5:20, 10:50] = 1
    da = RasterLayer(mask, np.array([[2.0, 0.0, 10.0], [0.0, 2.0, 10.0]]), fill_value=0)  # 0.5 m cells
    return CityMap("TST", lanes, lane_width_m=3.9, driveable_area=da)


def test_lane_segment_round_trip() -> None:
    city = _city()
    for ls in city.lane_segments.values():
        msg = conv.lane_segment_to_msg(ls)
        back = conv.msg_to_lane_segment(msg)
        assert back.id == ls.id and back.turn_direction == ls.turn_direction
        assert back.successors == ls.successors and back.predecessors == ls.predecessors
        assert (back.l_neighbor_id, back.r_neighbor_id) == (ls.l_neighbor_id, ls.r_neighbor_id)
        np.testing.assert_allclose(back.centerline[:, :2], ls.centerline)
        assert (
            back.is_intersection == ls.is_intersection and back.has_traffic_control == ls.has_traffic_control
        )
    msg = conv.lane_segment_to_msg(city.lane_segments[1])
    assert msg.right_neighbor_id == LaneSegmentMsg.NO_NEIGHBOR and msg.left_neighbor_id == 2


def test_marker_classes_and_grid() -> None:
    city = _city()
    header = Header(frame_id="map")
    markers = conv.lanes_marker_array(city, header).markers
    assert [m.ns for m in markers] == [
        "tst/centerlines",
        "tst/intersection",
        "tst/left_turn",
        "tst/right_turn",
    ]
    # straight 3-point lanes simplify to one segment (2 LINE_LIST points); unsimplified: 2 segments
    assert [len(m.points) for m in markers] == [2, 2, 2, 2]
    full = conv.lanes_marker_array(city, header, simplify_m=0.0).markers
    assert [len(m.points) for m in full] == [4, 4, 4, 4]
    grid = conv.driveable_area_grid(city, 0.5, header, max_cells=10_000)
    assert grid is not None and (grid.info.width, grid.info.height) == (60, 40)
    data = np.array(grid.data).reshape(40, 60)
    # city → image: col = 2x + 10 → the raster's origin is at x = -5, y = -5
    assert grid.info.origin.position.x == pytest.approx(
        -5.0
    ) and grid.info.origin.position.y == pytest.approx(-5.0)
    np.testing.assert_array_equal(data == 0, city.driveable_area.array == 1)
    coarse = conv.driveable_area_grid(city, 0.5, header, max_cells=1000)
    assert coarse is not None and coarse.info.resolution == pytest.approx(1.0) and coarse.info.width == 30


def test_image_round_trip() -> None:
    m = ArgoverseMap([_city()])
    img = m.render_local_map_bev_cv2(np.array([10.0, 5.0]), 20.0, 0.5)
    msg = conv.rgb_image_msg(img, Header())
    assert msg.step == 3 * msg.width
    np.testing.assert_array_equal(conv.image_msg_to_array(msg), img)


def test_centerline_round_trip_through_serialisation() -> None:
    from rclpy.serialization import deserialize_message, serialize_message

    from argo_msgs.srv import GetCandidateCenterlines

    rng = np.random.default_rng(0)
    lines = [rng.uniform(-5e3, 5e3, (n, 2)) for n in (2, 150, 317)]
    resp = GetCandidateCenterlines.Response()
    resp.candidates = [conv.centerline_to_msg([i, 40 + i], xy) for i, xy in enumerate(lines)]
    back = deserialize_message(serialize_message(resp), GetCandidateCenterlines.Response)
    for i, (xy, msg) in enumerate(zip(lines, back.candidates, strict=True)):
        np.testing.assert_array_equal(conv.centerline_from_msg(msg), xy)  # float64: exact
        assert list(msg.lane_ids) == [i, 40 + i]
    assert conv.centerline_from_msg(conv.centerline_to_msg([], np.zeros((0, 2)))).shape == (0, 2)
    bad = conv.centerline_to_msg([1], lines[0])
    bad.y = [0.0]
    with pytest.raises(ValueError, match="2 x but 1 y"):
        conv.centerline_from_msg(bad)
