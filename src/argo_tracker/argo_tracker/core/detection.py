"""Step 4: vehicle detections from segments — shape and volume gates, smallest-enclosing-circle centre.

Per-segment statistics (counts, z range, axis-aligned extent) are computed for all segments at
once with ``np.*.reduceat`` over label-sorted points; only segments that pass those coarse gates get
the per-segment OpenCV calls (``minAreaRect`` for length/width/heading, ``minEnclosingCircle`` for
the paper's centre). Every detection gets the same predefined vehicle box (the paper).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from argo_common.core.typing import NDArrayFloat
from argo_tracker.core.config import DetectionConfig


@dataclass
class Detections:
    """K vehicle detections in the city frame."""

    center_m: NDArrayFloat = field(default_factory=lambda: np.zeros((0, 3)))  # (K, 3): MEC centre, box z
    radius_m: NDArrayFloat = field(default_factory=lambda: np.zeros(0))  # MEC radius
    extent_m: NDArrayFloat = field(default_factory=lambda: np.zeros((0, 3)))  # (length, width, height)
    points_yaw_rad: NDArrayFloat = field(default_factory=lambda: np.zeros(0))  # long-axis heading (mod pi)
    num_points: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    points_xy: list[NDArrayFloat] = field(default_factory=list)  # per detection (n_k, 2), for ICP
    segment_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def __len__(self) -> int:
        return len(self.center_m)


def smallest_enclosing_circle(xy: NDArrayFloat) -> tuple[NDArrayFloat, float]:
    """Centre (2,) and radius of the smallest circle enclosing (n, 2) points (OpenCV, exact)."""
    (cx, cy), r = cv2.minEnclosingCircle(np.ascontiguousarray(xy, dtype=np.float32).reshape(-1, 1, 2))
    return np.array([cx, cy], dtype=np.float64), float(r)


def min_area_rect(xy: NDArrayFloat) -> tuple[NDArrayFloat, float, float, float]:
    """(centre (2,), length >= width, width, yaw of the length axis in [-pi/2, pi/2))."""
    (cx, cy), (w, h), angle_deg = cv2.minAreaRect(
        np.ascontiguousarray(xy, dtype=np.float32).reshape(-1, 1, 2)
    )
    yaw = np.deg2rad(angle_deg)
    if h > w:
        w, h, yaw = h, w, yaw + np.pi / 2
    yaw = (yaw + np.pi / 2) % np.pi - np.pi / 2
    return np.array([cx, cy], dtype=np.float64), float(w), float(h), float(yaw)


def detect_vehicles(
    points_city: NDArrayFloat,
    labels: np.ndarray,
    ground_height: NDArrayFloat | None,
    config: DetectionConfig,
) -> Detections:
    """Gate the segments of ``labels`` (-1 = none) and return the vehicle detections.

    ``ground_height`` (N,) is the ground under each point (NaN unknown): the segment height is
    measured from it when known, else from the segment's lowest point.
    """
    sel = labels >= 0
    if not np.any(sel):
        return Detections()
    lab = labels[sel]
    pts = np.asarray(points_city)[sel]
    order = np.argsort(lab, kind="stable")
    lab, pts = lab[order], pts[order]
    gnd = None if ground_height is None else np.asarray(ground_height)[sel][order]
    seg_ids, starts, counts = np.unique(lab, return_index=True, return_counts=True)
    x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
    xmin, xmax = np.minimum.reduceat(x, starts), np.maximum.reduceat(x, starts)
    ymin, ymax = np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts)
    zmin, zmax = np.minimum.reduceat(z, starts), np.maximum.reduceat(z, starts)
    base = zmin
    if gnd is not None:
        g = np.where(np.isfinite(gnd), gnd, np.inf)
        gmin = np.minimum.reduceat(g, starts)
        base = np.where(np.isfinite(gmin), np.minimum(gmin, zmin), zmin)
    height = zmax - base
    diag = np.hypot(xmax - xmin, ymax - ymin)
    coarse = (
        (height >= config.min_height_m)
        & (height <= config.max_height_m + 0.5)
        & (diag <= np.hypot(config.max_length_m, config.max_width_m))
        & (diag >= config.min_length_m * 0.7)
    )
    box_h = float(config.box_size_m[2])
    centers, radii, extents, yaws, npts, xy_list, ids = [], [], [], [], [], [], []
    ends = np.r_[starts[1:], len(lab)]
    for k in np.flatnonzero(coarse):  # a loop over candidate segments (tens), never over points
        seg_xy = pts[starts[k] : ends[k], :2]
        _, length, width, yaw = min_area_rect(seg_xy)
        volume = length * width * height[k]
        if not (
            config.min_length_m <= length <= config.max_length_m
            and width <= config.max_width_m
            and config.min_height_m <= height[k] <= config.max_height_m
            and config.min_volume_m3 <= volume <= config.max_volume_m3
        ):
            continue
        c, r = smallest_enclosing_circle(seg_xy)
        centers.append([c[0], c[1], base[k] + 0.5 * box_h])
        radii.append(r)
        extents.append([length, width, height[k]])
        yaws.append(yaw)
        npts.append(int(counts[k]))
        xy_list.append(seg_xy)
        ids.append(int(seg_ids[k]))
    if not centers:
        return Detections()
    return Detections(
        center_m=np.asarray(centers, dtype=np.float64),
        radius_m=np.asarray(radii),
        extent_m=np.asarray(extents, dtype=np.float64),
        points_yaw_rad=np.asarray(yaws),
        num_points=np.asarray(npts, dtype=np.int64),
        points_xy=xy_list,
        segment_ids=np.asarray(ids, dtype=np.int64),
    )
