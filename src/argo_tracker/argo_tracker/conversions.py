"""argo_tracker core types <-> ROS messages (no Node here)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Vector3
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from argo_common.core.objects import ObjectState
from argo_common.core.se3 import SE3
from argo_common.ros.conversions import (
    array_to_pointcloud2,
    ns_to_time,
    objects_to_array_msg,
    yaw_to_quaternion,
)
from argo_tracker.core.camera_mask import PinholeCamera
from argo_tracker.core.errors import MapUnavailableError, PointCloudError
from argo_tracker.core.map_access import LaneInfo, MapTile

OCC_FREE = 0  # argo_msgs/GetLocalMap: 0 = inside (driveable / ROI), 100 = outside


def tile_from_local_map(resp) -> MapTile:  # argo_msgs.srv.GetLocalMap.Response -> MapTile
    """The rasters of a ``GetLocalMap`` response (grids share ``driveable.info``)."""
    info = resp.driveable.info
    h, w = int(info.height), int(info.width)
    if h * w == 0:
        raise MapUnavailableError(f"GetLocalMap returned an empty tile ({resp.message!r})")
    drive = np.asarray(resp.driveable.data, dtype=np.int8)
    roi = np.asarray(resp.roi.data, dtype=np.int8)
    ground = np.asarray(resp.ground_height, dtype=np.float32)
    if drive.size != h * w or roi.size != h * w:
        raise MapUnavailableError(f"GetLocalMap grids have {drive.size}/{roi.size} cells, info says {h}x{w}")
    if ground.size != h * w:  # a map without ground height: NaN (the tracker falls back to a plane)
        ground = np.full(h * w, np.nan, dtype=np.float32)
    return MapTile(
        np.array([info.origin.position.x, info.origin.position.y]),
        float(info.resolution),
        drive.reshape(h, w) == OCC_FREE,
        roi.reshape(h, w) == OCC_FREE,
        ground.reshape(h, w),
    )


def lane_graph_from_segments(resp) -> dict[int, tuple[np.ndarray, list[int]]]:
    """``GetLaneSegments`` response -> {lane id: (centerline (M, 2), successor ids)} of its valid
    segments (invalid ids are left out)."""
    from argo_map_server.conversions import msgs_to_points

    return {
        int(s.id): (
            msgs_to_points(s.centerline)[:, :2],
            [int(i) for i in s.successors],
        )
        for s, ok in zip(resp.segments, resp.valid)
        if ok
    }


def lane_info_from_nearest(resp, in_intersection: np.ndarray) -> LaneInfo:
    """``GetNearestCenterline`` response (+ intersection flags per point) -> LaneInfo."""
    valid = np.asarray(resp.valid, dtype=bool)
    d = np.stack(
        [np.asarray(resp.direction_x, dtype=np.float64), np.asarray(resp.direction_y, dtype=np.float64)], 1
    )
    conf = np.where(valid, np.asarray(resp.confidence, dtype=np.float64), 0.0)
    d[~valid] = 0.0
    return LaneInfo(d.reshape(-1, 2), conf, np.asarray(in_intersection, dtype=bool))


def tracks_msg(objects: Sequence[ObjectState], frame_id: str, timestamp_ns: int):
    return objects_to_array_msg(objects, frame_id, timestamp_ns)


_PALETTE = np.array(
    [[0.12, 0.47, 0.71], [1.0, 0.5, 0.05], [0.17, 0.63, 0.17], [0.84, 0.15, 0.16], [0.58, 0.4, 0.74],
     [0.55, 0.34, 0.29], [0.89, 0.47, 0.76], [0.5, 0.5, 0.5], [0.74, 0.74, 0.13], [0.09, 0.75, 0.81]]
)  # fmt: skip


def track_markers(
    objects: Sequence[ObjectState], frame_id: str, timestamp_ns: int, lifetime_s: float = 0.3
) -> MarkerArray:
    """A DELETEALL, then one CUBE and one id TEXT marker per track (colour by id)."""
    header = Header(frame_id=frame_id, stamp=ns_to_time(timestamp_ns))
    life = Duration(sec=int(lifetime_s), nanosec=int((lifetime_s % 1) * 1e9))
    markers = [Marker(header=header, action=Marker.DELETEALL)]
    for i, o in enumerate(objects):
        key = int(o.track_id) if o.track_id.isdigit() else i
        r, g, b = _PALETTE[key % len(_PALETTE)]
        cube = Marker(
            header=header, ns="tracks", id=2 * key, type=Marker.CUBE, action=Marker.ADD, lifetime=life
        )
        cube.pose.position = Point(x=float(o.center_m[0]), y=float(o.center_m[1]), z=float(o.center_m[2]))
        cube.pose.orientation = yaw_to_quaternion(o.yaw_rad)
        cube.scale = Vector3(x=float(o.size_m[0]), y=float(o.size_m[1]), z=float(o.size_m[2]))
        cube.color = ColorRGBA(r=float(r), g=float(g), b=float(b), a=0.5)
        text = Marker(header=header, ns="track_ids", id=2 * key + 1, type=Marker.TEXT_VIEW_FACING,
                      action=Marker.ADD, lifetime=life, text=o.track_id)  # fmt: skip
        text.pose.position = Point(
            x=float(o.center_m[0]), y=float(o.center_m[1]), z=float(o.center_m[2] + 0.5 * o.size_m[2] + 0.5)
        )
        text.pose.orientation.w = 1.0
        text.scale.z = 1.0
        text.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
        markers += [cube, text]
    return MarkerArray(markers=markers)


_DEBUG_DTYPE = np.dtype([("x", np.float32), ("y", np.float32), ("z", np.float32), ("label", np.int32)])


def debug_cloud(
    points_xyz: np.ndarray, labels: np.ndarray | None, frame_id: str, timestamp_ns: int
) -> PointCloud2:
    """x, y, z (+ int32 segment label, -1 none) debug cloud."""
    arr = np.empty(len(points_xyz), dtype=_DEBUG_DTYPE)
    arr["x"], arr["y"], arr["z"] = points_xyz[:, 0], points_xyz[:, 1], points_xyz[:, 2]
    arr["label"] = -1 if labels is None else labels
    return array_to_pointcloud2(arr, Header(frame_id=frame_id, stamp=ns_to_time(timestamp_ns)))


def mask_from_image(msg: Image) -> np.ndarray:
    """A mono8 / 8UC1 instance mask -> (H, W) uint8 (non-zero = some object)."""
    if msg.encoding not in ("mono8", "8UC1"):
        raise PointCloudError(f"mask image encoding {msg.encoding!r}: expected mono8")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    buf = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if buf.size < h * step:
        raise PointCloudError(f"mask image has {buf.size} bytes, expected {h}x{step}")
    return buf[: h * step].reshape(h, step)[:, :w]


def camera_from_info(name: str, info: CameraInfo, egovehicle_SE3_camera: SE3) -> PinholeCamera:
    return PinholeCamera(
        name,
        np.asarray(info.k, dtype=np.float64).reshape(3, 3),
        egovehicle_SE3_camera,
        int(info.width),
        int(info.height),
    )
