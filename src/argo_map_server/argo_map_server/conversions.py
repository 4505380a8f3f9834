"""argo_map_server core types <-> ROS messages (no Node here)."""

from __future__ import annotations

import array

import numpy as np
import shapely
from geometry_msgs.msg import Point
from nav_msgs.msg import MapMetaData, OccupancyGrid
from sensor_msgs.msg import Image
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from argo_map_server.core import CityMap, LaneSegment
from argo_map_server.core.raster import RasterLayer
from argo_map_server.core.render import (
    COLOR_CENTERLINE,
    COLOR_INTERSECTION,
    COLOR_LEFT_TURN,
    COLOR_RIGHT_TURN,
)
from argo_msgs.msg import Centerline
from argo_msgs.msg import LaneSegment as LaneSegmentMsg

TURN_TO_MSG = {
    "NONE": LaneSegmentMsg.TURN_NONE,
    "LEFT": LaneSegmentMsg.TURN_LEFT,
    "RIGHT": LaneSegmentMsg.TURN_RIGHT,
}
OCC_FREE = 0  # inside (driveable / ROI)
OCC_OCCUPIED = 100  # outside


def points_to_msgs(xyz: np.ndarray) -> list[Point]:
    """(N,2|3) array → geometry_msgs/Point list (z = 0 for 2D)."""
    arr = np.asarray(xyz, dtype=np.float64)
    if arr.shape[1] == 2:
        return [Point(x=x, y=y, z=0.0) for x, y in arr.tolist()]
    return [Point(x=x, y=y, z=z) for x, y, z in arr[:, :3].tolist()]


def msgs_to_points(points: list[Point]) -> np.ndarray:
    return np.array([[p.x, p.y, p.z] for p in points], dtype=np.float64).reshape(-1, 3)


def lane_segment_to_msg(ls: LaneSegment) -> LaneSegmentMsg:
    msg = LaneSegmentMsg()
    msg.id = int(ls.id)
    msg.centerline = points_to_msgs(ls.centerline)
    msg.polygon = points_to_msgs(ls.polygon)
    msg.is_intersection = bool(ls.is_intersection)
    msg.turn_direction = TURN_TO_MSG[ls.turn_direction]
    msg.has_traffic_control = bool(ls.has_traffic_control)
    msg.predecessors = [int(i) for i in ls.predecessors]
    msg.successors = [int(i) for i in ls.successors]
    msg.left_neighbor_id = LaneSegmentMsg.NO_NEIGHBOR if ls.l_neighbor_id is None else int(ls.l_neighbor_id)
    msg.right_neighbor_id = LaneSegmentMsg.NO_NEIGHBOR if ls.r_neighbor_id is None else int(ls.r_neighbor_id)
    return msg


def msg_to_lane_segment(msg: LaneSegmentMsg) -> LaneSegment:
    turn = {v: k for k, v in TURN_TO_MSG.items()}[msg.turn_direction]
    return LaneSegment(
        id=int(msg.id),
        centerline=msgs_to_points(msg.centerline),
        polygon=msgs_to_points(msg.polygon),
        is_intersection=bool(msg.is_intersection),
        turn_direction=turn,  # type: ignore[arg-type]
        has_traffic_control=bool(msg.has_traffic_control),
        predecessors=list(msg.predecessors),
        successors=list(msg.successors),
        l_neighbor_id=None
        if msg.left_neighbor_id == LaneSegmentMsg.NO_NEIGHBOR
        else int(msg.left_neighbor_id),
        r_neighbor_id=None
        if msg.right_neighbor_id == LaneSegmentMsg.NO_NEIGHBOR
        else int(msg.right_neighbor_id),
    )


def centerline_to_msg(lane_ids: list[int], xy: np.ndarray) -> Centerline:
    msg = Centerline()
    msg.lane_ids = array.array("q", np.asarray(lane_ids, dtype=np.int64).tobytes())
    pts = np.asarray(xy, dtype=np.float64)
    msg.x = array.array("d", np.ascontiguousarray(pts[:, 0]).tobytes())
    msg.y = array.array("d", np.ascontiguousarray(pts[:, 1]).tobytes())
    return msg


def centerline_from_msg(msg: Centerline) -> np.ndarray:
    """(M, 2) vertices of a Centerline message (ValueError when x and y differ in length)."""
    x, y = np.frombuffer(msg.x, dtype=np.float64), np.frombuffer(msg.y, dtype=np.float64)
    if len(x) != len(y):
        raise ValueError(f"Centerline with {len(x)} x but {len(y)} y values")
    return np.stack([x, y], axis=1)


def grid_msg(mask: np.ndarray, origin_xy: np.ndarray, resolution_m: float, header: Header) -> OccupancyGrid:
    """(H, W) bool mask (True = inside) → OccupancyGrid (0 inside, 100 outside), origin lower-left."""
    h, w = mask.shape
    msg = OccupancyGrid()
    msg.header = header
    info = MapMetaData()
    info.map_load_time = header.stamp
    info.resolution = float(resolution_m)
    info.width = int(w)
    info.height = int(h)
    info.origin.position.x = float(origin_xy[0])
    info.origin.position.y = float(origin_xy[1])
    info.origin.orientation.w = 1.0
    msg.info = info
    data = np.where(mask, OCC_FREE, OCC_OCCUPIED).astype(np.int8)
    msg.data = array.array("b", data.tobytes())
    return msg


def raster_extent(layer: RasterLayer) -> tuple[float, float, float, float]:
    """City-frame bounding box (x_min, y_min, x_max, y_max) of a raster layer."""
    h, w = layer.shape
    corners = layer.image_to_city(np.array([[0.0, 0.0], [w, 0.0], [0.0, h], [w, h]]))
    return (
        float(corners[:, 0].min()),
        float(corners[:, 1].min()),
        float(corners[:, 0].max()),
        float(corners[:, 1].max()),
    )


def driveable_area_grid(
    city_map: CityMap, resolution_m: float, header: Header, max_cells: int
) -> OccupancyGrid | None:
    """The whole driveable area of a city resampled to an OccupancyGrid (None without a raster).

    The resolution is coarsened (doubled) until the grid fits in ``max_cells``.
    """
    layer = city_map.driveable_layer()
    if layer is None:
        return None
    x0, y0, x1, y1 = raster_extent(layer)
    res = float(resolution_m)
    while True:
        w = max(1, int(np.ceil((x1 - x0) / res)))
        h = max(1, int(np.ceil((y1 - y0) / res)))
        if w * h <= max_cells:
            break
        res *= 2.0
    a = layer.affine
    native = a[0, 1] == 0 and a[1, 0] == 0 and a[0, 0] > 0 and np.isclose(a[0, 0], a[1, 1])
    if native and not layer.round_city and np.isclose(1.0 / a[0, 0], res):
        # the raster already is such a grid (rows growing with y): no resampling
        origin = layer.image_to_city(np.array([[0.0, 0.0]]))[0]
        return grid_msg(layer.array == 1, origin, res, header)
    cols, rows = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    pts = np.column_stack([x0 + cols.ravel() * res, y0 + rows.ravel() * res])
    mask = (layer.values_at(pts) == 1).reshape(h, w)
    return grid_msg(mask, np.array([x0, y0]), res, header)


def _rgba(rgb: tuple[int, int, int], a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=rgb[0] / 255.0, g=rgb[1] / 255.0, b=rgb[2] / 255.0, a=a)


LANE_CLASSES = (
    ("centerlines", COLOR_CENTERLINE),
    ("intersection", COLOR_INTERSECTION),
    ("left_turn", COLOR_LEFT_TURN),
    ("right_turn", COLOR_RIGHT_TURN),
)


def lane_class(ls: LaneSegment) -> int:
    if ls.turn_direction == "LEFT":
        return 2
    if ls.turn_direction == "RIGHT":
        return 3
    return 1 if ls.is_intersection else 0


def lanes_marker_array(
    city_map: CityMap, header: Header, line_width_m: float = 0.15, simplify_m: float = 0.05
) -> MarkerArray:
    """Centerlines as one LINE_LIST marker per class (other / intersection / left / right turn).

    Centerlines are simplified (Douglas-Peucker, ``simplify_m``) for display, which drops most
    vertices of straight lanes; 0 keeps every vertex.
    """
    lanes = list(city_map.lane_segments.values())
    klass = np.array([lane_class(ls) for ls in lanes], dtype=np.int64)
    lines = shapely.linestrings(
        np.concatenate([ls.centerline[:, :2] for ls in lanes]),
        indices=np.repeat(np.arange(len(lanes)), [len(ls.centerline) for ls in lanes]),
    )
    if simplify_m > 0:
        lines = shapely.simplify(lines, simplify_m, preserve_topology=False)
    coords, owner = shapely.get_coordinates(lines, return_index=True)
    # consecutive vertices of the same lane form a segment
    same = owner[1:] == owner[:-1]
    starts, ends, seg_lane = coords[:-1][same], coords[1:][same], owner[:-1][same]
    seg_class = klass[seg_lane]
    out = MarkerArray()
    for k, (ns, color) in enumerate(LANE_CLASSES):
        sel = seg_class == k
        m = Marker()
        m.header = header
        m.ns = f"{city_map.city_name.lower()}/{ns}"
        m.id = k
        m.type = Marker.LINE_LIST
        m.action = Marker.ADD if sel.any() else Marker.DELETE
        m.pose.orientation.w = 1.0
        m.scale.x = float(line_width_m)
        m.color = _rgba(color)
        m.frame_locked = True
        if sel.any():
            pairs = np.stack([starts[sel], ends[sel]], axis=1).reshape(-1, 2)
            m.points = points_to_msgs(pairs)
        out.markers.append(m)
    return out


def rgb_image_msg(img: np.ndarray, header: Header) -> Image:
    msg = Image()
    msg.header = header
    msg.height, msg.width = int(img.shape[0]), int(img.shape[1])
    msg.encoding = "rgb8"
    msg.is_bigendian = 0
    msg.step = int(img.shape[1] * 3)
    msg.data = array.array("B", np.ascontiguousarray(img, dtype=np.uint8).tobytes())
    return msg


def image_msg_to_array(msg: Image) -> np.ndarray:
    return np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(msg.height, msg.width, 3)
