"""The map of one city: lane graph, spatial indexes built once, raster layers."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import InitVar, dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt
import shapely
from shapely import STRtree

from argo_common.core.typing import NDArrayBool, NDArrayFloat, NDArrayInt

from .errors import InvalidQueryError, MissingLayerError, UnknownLaneError
from .lane_segment import LaneSegment, LaneSemanticLabel
from .raster import RasterLayer, dilate_by_l2

#: ROI = driveable area dilated by this much (Argoverse paper / both reference APIs).
ROI_ISOCONTOUR_M = 5.0
GROUND_HEIGHT_THRESHOLD_M = 0.3


def as_points(points: NDArrayFloat, min_dim: int = 2, name: str = "points") -> NDArrayFloat:
    """Validate (N,2|3) (or a single (2,)/(3,) point) and return float64 (N,D)."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim == 1 and pts.shape[0] in (2, 3):
        pts = pts[None, :]
    if pts.ndim != 2 or pts.shape[1] not in (2, 3) or pts.shape[1] < min_dim:
        want = "(N,3)" if min_dim == 3 else "(N,2) or (N,3)"
        raise InvalidQueryError(f"{name} must be {want}, got shape {pts.shape}")
    return pts


@dataclass(frozen=True)
class LocalRasters:
    """A square raster tile (see :meth:`CityMap.get_local_rasters`)."""

    origin_xy: NDArrayFloat  # lower-left corner
    resolution_m: float
    driveable: NDArrayBool  # (H, W)
    roi: NDArrayBool  # (H, W)
    ground_height: npt.NDArray[np.float32]  # (H, W), NaN unknown


@dataclass
class CityMap:
    """Lane segments of one city with their indexes and raster layers.

    Indexes (built once in ``__post_init__``): an STRtree over lane polygons (containment, boxes),
    an STRtree over individual centerline segments (nearest lane, direction), and flat arrays of
    the segments' tangents and owning lanes.
    """

    city_name: str
    lane_segments: dict[int, LaneSegment]
    lane_width_m: float
    driveable_area: RasterLayer | None = None
    ground_height: RasterLayer | None = None
    source: Path | None = None
    has_topology: bool = True
    roi_dilation_m: float = ROI_ISOCONTOUR_M
    #: vector drivable-area polygons (AV2) and pedestrian crossings (AV2), each (P,2|3)
    drivable_area_polygons: list[NDArrayFloat] = field(default_factory=list)
    pedestrian_crossings: list[NDArrayFloat] = field(default_factory=list)
    _roi: RasterLayer | None = field(default=None, init=False, repr=False)
    _driveable_factory: Callable[[], RasterLayer] | None = field(default=None, init=False, repr=False)
    #: memo of lane-graph expansions (see ``candidates._expand``), bounded, cleared on re-index
    _expansions: dict[tuple[int, float, int, bool], list[list[int]]] = field(
        default_factory=dict, init=False, repr=False
    )
    #: each lane's successors / predecessors that exist in the map (the lane-graph search)
    successors_in_map: dict[int, list[int]] = field(default_factory=dict, init=False, repr=False)
    predecessors_in_map: dict[int, list[int]] = field(default_factory=dict, init=False, repr=False)
    #: optional (centerline points, counts, polygon points, counts) already concatenated in lane order
    flat_geometry: InitVar[tuple[NDArrayFloat, NDArrayInt, NDArrayFloat, NDArrayInt] | None] = None

    def __post_init__(
        self, flat_geometry: tuple[NDArrayFloat, NDArrayInt, NDArrayFloat, NDArrayInt] | None
    ) -> None:
        self.build_index(flat_geometry)

    # ------------------------------------------------------------------ indexes
    def build_index(
        self, flat_geometry: tuple[NDArrayFloat, NDArrayInt, NDArrayFloat, NDArrayInt] | None = None
    ) -> None:
        lanes = list(self.lane_segments.values())
        self._expansions.clear()
        self.successors_in_map = {
            lid: [c for c in ls.successors if c in self.lane_segments]
            for lid, ls in self.lane_segments.items()
        }
        self.predecessors_in_map = {
            lid: [c for c in ls.predecessors if c in self.lane_segments]
            for lid, ls in self.lane_segments.items()
        }
        self.lane_ids: NDArrayInt = np.array([ls.id for ls in lanes], dtype=np.int64)
        self._row_of = {int(i): r for r, i in enumerate(self.lane_ids)}
        if not lanes:
            self.polygons = np.array([], dtype=object)
            self.polygon_tree = STRtree([])
            self.centerline_tree = STRtree([])
            self.seg_start = np.zeros((0, 1, 2))
            self.seg_vec = np.zeros((0, 1, 2))
            self.seg_len2 = np.zeros((0, 1))
            self.lane_length_m: NDArrayFloat = np.zeros(0)
            self._length_of: dict[int, float] = {}
            return
        if flat_geometry is not None:
            cl_pts, cl_counts, poly_pts, poly_counts = flat_geometry
            cl_pts, poly_pts = cl_pts[:, :2], poly_pts[:, :2]
        else:
            cl_counts = np.array([len(ls.centerline) for ls in lanes])
            cl_pts = np.concatenate([ls.centerline[:, :2] for ls in lanes], axis=0)
            poly_counts = np.array([len(ls.polygon) for ls in lanes])
            poly_pts = np.concatenate([ls.polygon[:, :2] for ls in lanes], axis=0)
        cl_off = np.concatenate([[0], np.cumsum(cl_counts)])
        self.polygons = _polygons_from_rings(poly_pts, poly_counts)
        self.polygon_tree = STRtree(self.polygons)
        lane_of_pt = np.repeat(np.arange(len(lanes)), cl_counts)
        self.centerline_tree = STRtree(shapely.linestrings(cl_pts, indices=lane_of_pt))
        # Padded per-lane segment table (L, K, 2) for exact nearest-segment refinement; padding
        # segments are NaN so they never win.
        k_max = int(cl_counts.max()) - 1
        nseg = cl_counts - 1
        is_seg = np.ones(len(cl_pts) - 1, dtype=bool)
        is_seg[cl_off[1:-1] - 1] = False
        start = cl_pts[:-1][is_seg]
        vec = cl_pts[1:][is_seg] - start
        lane_row = np.repeat(np.arange(len(lanes)), nseg)
        pos = np.arange(len(start)) - np.repeat(np.cumsum(nseg) - nseg, nseg)
        self.seg_start = np.full((len(lanes), k_max, 2), np.nan)
        self.seg_vec = np.full((len(lanes), k_max, 2), np.nan)
        self.seg_start[lane_row, pos] = start
        self.seg_vec[lane_row, pos] = vec
        self.seg_len2 = np.einsum("lkd,lkd->lk", self.seg_vec, self.seg_vec)
        self.lane_length_m = np.nansum(np.sqrt(self.seg_len2), axis=1)
        # unit directions at the start and the end of every lane (for the straightest successor)
        last_seg = nseg - 1
        rows_all = np.arange(len(lanes))
        self._start_dir = _unit_rows(self.seg_vec[:, 0])
        self._end_dir = _unit_rows(self.seg_vec[rows_all, last_seg])
        self._length_of = dict(zip(self.lane_ids.tolist(), self.lane_length_m.tolist(), strict=True))
        self._cl_points = cl_pts
        self._cl_offsets = cl_off

    def row(self, lane_id: int) -> int:
        try:
            return self._row_of[int(lane_id)]
        except KeyError:
            raise UnknownLaneError(int(lane_id), self.city_name) from None

    def lane(self, lane_id: int) -> LaneSegment:
        try:
            return self.lane_segments[int(lane_id)]
        except KeyError:
            raise UnknownLaneError(int(lane_id), self.city_name) from None

    def lane_length(self, lane_id: int) -> float:
        """2D length of the lane's centerline in metres."""
        try:
            return self._length_of[int(lane_id)]
        except KeyError:
            raise UnknownLaneError(int(lane_id), self.city_name) from None

    def straightest(self, lane_id: int, children: list[int], backward: bool = False) -> int:
        """The child (successor, or predecessor when ``backward``) that turns least from ``lane_id``."""
        if len(children) == 1:
            return children[0]
        r = self._row_of[int(lane_id)]
        rows = [self._row_of[int(c)] for c in children]
        if backward:
            cos = self._end_dir[rows] @ self._start_dir[r]
        else:
            cos = self._start_dir[rows] @ self._end_dir[r]
        return children[int(np.argmax(np.nan_to_num(cos, nan=-2.0)))]

    def has_lane(self, lane_id: int) -> bool:
        return int(lane_id) in self.lane_segments

    # ------------------------------------------------------------------ rasters
    @property
    def has_ground_height(self) -> bool:
        return self.ground_height is not None

    def set_lazy_driveable_area(self, factory: Callable[[], RasterLayer]) -> None:
        """Build the driveable-area raster on first use (derived rasters of centerline-only maps)."""
        self._driveable_factory = factory

    def driveable_layer(self) -> RasterLayer | None:
        if self.driveable_area is None and self._driveable_factory is not None:
            self.driveable_area = self._driveable_factory()
            self._driveable_factory = None
        return self.driveable_area

    @property
    def roi(self) -> RasterLayer | None:
        """Driveable area dilated by 5 m (L2), computed on first use and cached."""
        da = self.driveable_layer()
        if self._roi is None and da is not None:
            scale = float(np.sqrt(abs(np.linalg.det(da.affine[:, :2]))))
            mask = dilate_by_l2(da.array.astype(np.uint8), self.roi_dilation_m * scale)
            self._roi = RasterLayer(mask, da.affine, fill_value=0, round_city=da.round_city)
        return self._roi

    def raster_layer(self, layer: str) -> RasterLayer:
        name = layer.lower().replace("drivable", "driveable")
        if name in ("driveable_area", "da"):
            out = self.driveable_layer()
        elif name == "roi":
            out = self.roi
        elif name == "ground_height":
            out = self.ground_height
        else:
            raise InvalidQueryError(f"unknown raster layer {layer!r} (driveable_area | roi | ground_height)")
        if out is None:
            raise MissingLayerError(name, self.city_name)
        return out

    def get_ground_height_at_xy(self, points: NDArrayFloat) -> NDArrayFloat:
        pts = as_points(points)
        if self.ground_height is None:
            return np.full(len(pts), np.nan)
        out: NDArrayFloat = self.ground_height.values_at(pts).astype(np.float64)
        return out

    def get_ground_points_boolean(
        self, points: NDArrayFloat, threshold_m: float = GROUND_HEIGHT_THRESHOLD_M
    ) -> NDArrayBool:
        pts = as_points(points, min_dim=3)
        if self.ground_height is None:
            return np.zeros(len(pts), dtype=bool)
        h = self.ground_height.values_at(pts).astype(np.float32, copy=False)
        dz = pts[:, 2] - h
        out: NDArrayBool = (np.abs(dz) <= threshold_m) | (dz < 0)
        return out

    def get_raster_layer_points_boolean(self, points: NDArrayFloat, layer: str) -> NDArrayBool:
        pts = as_points(points)
        out: NDArrayBool = self.raster_layer(layer).values_at(pts) == 1
        return out

    def get_local_rasters(
        self, center_xy: NDArrayFloat, size_m: float, resolution_m: float = 1.0, max_cells: int = 4_000_000
    ) -> LocalRasters:
        """Square tile of the driveable area, ROI and ground height around ``center_xy``.

        Cell (row, col) covers ``origin + (col, row)·res`` to ``+ res`` (row-major, origin at the
        lower-left corner, rows growing with y); values are sampled at the cell centres.
        """
        c = np.asarray(center_xy, dtype=np.float64).reshape(-1)[:2]
        if not np.isfinite(c).all():
            raise InvalidQueryError(f"local map centre must be finite, got {c.tolist()}")
        if not (np.isfinite(size_m) and size_m > 0 and np.isfinite(resolution_m) and resolution_m > 0):
            raise InvalidQueryError(f"size_m and resolution_m must be positive, got {size_m}, {resolution_m}")
        n = max(1, round(float(size_m) / float(resolution_m)))
        if n * n > max_cells:
            raise InvalidQueryError(f"local map of {n}x{n} cells exceeds the limit of {max_cells} cells")
        origin = c - 0.5 * n * resolution_m
        cols, rows = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5)
        pts = np.column_stack(
            [origin[0] + cols.ravel() * resolution_m, origin[1] + rows.ravel() * resolution_m]
        )
        da_layer = self.driveable_layer()
        roi_layer = self.roi
        da = (da_layer.values_at(pts) == 1) if da_layer is not None else np.zeros(len(pts), dtype=bool)
        roi = (roi_layer.values_at(pts) == 1) if roi_layer is not None else np.zeros(len(pts), dtype=bool)
        gh = self.get_ground_height_at_xy(pts).astype(np.float32)
        return LocalRasters(
            origin, float(resolution_m), da.reshape(n, n), roi.reshape(n, n), gh.reshape(n, n)
        )

    # ------------------------------------------------------------------ lanes
    def nearest_on_lanes(
        self, points: NDArrayFloat, max_distance_m: float | None = None
    ) -> tuple[NDArrayInt, NDArrayFloat, NDArrayFloat]:
        """Nearest lane centerline per point: (lane row (−1: none), distance, unit tangent (N,2)).

        The STRtree over lane centerlines finds the lane; the segment table then gives the exact
        foot point and tangent, vectorised over points. NaN input and points farther than
        ``max_distance_m`` get row −1, distance inf and a NaN tangent.
        """
        pts = as_points(points)[:, :2]
        n = len(pts)
        row = np.full(n, -1, dtype=np.int64)
        dist = np.full(n, np.inf)
        tangent = np.full((n, 2), np.nan)
        ok = np.isfinite(pts).all(axis=1)
        if len(self.lane_ids) == 0 or not ok.any():
            return row, dist, tangent
        (qi, ti), _ = self.centerline_tree.query_nearest(
            shapely.points(pts[ok]), max_distance=max_distance_m, return_distance=True, all_matches=False
        )
        idx = np.flatnonzero(ok)[qi]
        row[idx] = ti
        dist[idx], tangent[idx] = self.distance_to_lanes(pts[idx], ti)
        return row, dist, tangent
        (qi, ti), _ = self.centerline_tree.query_nearest(
            shapely.points(pts[ok]), max_distance=max_distance_m, return_distance=True, all_matches=False
        )
        idx = np.flatnonzero(ok)[qi]
        p = pts[idx]
        start = self.seg_start[ti]  # (Q,K,2)
        vec = self.seg_vec[ti]
        len2 = self.seg_len2[ti]
        rel = p[:, None, :] - start
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.clip(np.einsum("qkd,qkd->qk", rel, vec) / len2, 0.0, 1.0)
        t = np.where(len2 > 0, t, 0.0)
        foot = start + t[..., None] * vec
        d2 = np.einsum("qkd,qkd->qk", p[:, None, :] - foot, p[:, None, :] - foot)
        d2 = np.where(np.isnan(d2), np.inf, d2)
        # the tangent of a degenerate (zero-length) segment is undefined: prefer real segments
        d2_tan = np.where(len2 > 0, d2, np.inf)
        k = np.argmin(d2_tan, axis=1)
        q = np.arange(len(idx))
        kd = np.argmin(d2, axis=1)
        row[idx] = ti
        dist[idx] = np.sqrt(d2[q, kd])
        v = vec[q, k]
        tangent[idx] = v / np.linalg.norm(v, axis=1, keepdims=True)
        return row, dist, tangent

    def distance_to_lanes(self, points: NDArrayFloat, rows: NDArrayInt) -> tuple[NDArrayFloat, NDArrayFloat]:
        """Distance from each point to the centerline of lane row ``rows[i]`` and the unit tangent there."""
        p = points[:, :2]
        start = self.seg_start[rows]  # (Q,K,2)
        vec = self.seg_vec[rows]
        len2 = self.seg_len2[rows]
        rel = p[:, None, :] - start
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.clip(np.einsum("qkd,qkd->qk", rel, vec) / len2, 0.0, 1.0)
        t = np.where(len2 > 0, t, 0.0)
        diff = rel - t[..., None] * vec
        d2 = np.einsum("qkd,qkd->qk", diff, diff)
        d2 = np.where(np.isnan(d2), np.inf, d2)
        q = np.arange(len(p))
        kd = np.argmin(d2, axis=1)
        # a zero-length segment has no tangent: take the nearest real one
        k = np.argmin(np.where(len2 > 0, d2, np.inf), axis=1)
        v = vec[q, k]
        tangent: NDArrayFloat = v / np.linalg.norm(v, axis=1, keepdims=True)
        dist: NDArrayFloat = np.sqrt(d2[q, kd])
        return dist, tangent

    def confidence_from_distance(self, dist: NDArrayFloat) -> NDArrayFloat:
        """1 on the centerline, 0.61 at the lane edge (one σ = half a lane width), → 0 far away."""
        sigma = 0.5 * self.lane_width_m
        out: NDArrayFloat = np.exp(-0.5 * (np.asarray(dist) / sigma) ** 2)
        return out

    def get_nearest_lane_ids(self, points: NDArrayFloat) -> NDArrayInt:
        row, _, _ = self.nearest_on_lanes(points)
        out = np.full(len(row), -1, dtype=np.int64)
        ok = row >= 0
        out[ok] = self.lane_ids[row[ok]]
        return out

    def get_lane_direction(self, points: NDArrayFloat) -> tuple[NDArrayFloat, NDArrayFloat]:
        row, dist, tangent = self.nearest_on_lanes(points)
        conf = np.zeros(len(row))
        ok = row >= 0
        conf[ok] = self.confidence_from_distance(dist[ok])
        return tangent, conf

    def get_nearest_centerline(self, xy: NDArrayFloat) -> tuple[int, NDArrayFloat, float]:
        pts = as_points(xy)
        if len(pts) != 1:
            raise InvalidQueryError(f"get_nearest_centerline takes one point, got {len(pts)}")
        row, dist, _ = self.nearest_on_lanes(pts)
        if row[0] < 0:
            raise InvalidQueryError(f"no centerline near {pts[0].tolist()} in the {self.city_name} map")
        lane_id = int(self.lane_ids[row[0]])
        return lane_id, self.lane_segments[lane_id].centerline, float(self.confidence_from_distance(dist[0]))

    def get_lane_ids_containing_points(self, points: NDArrayFloat) -> tuple[NDArrayInt, NDArrayInt]:
        """Pairs (point index, lane id) for every lane polygon containing a point (boundary included)."""
        pts = as_points(points)[:, :2]
        ok = np.isfinite(pts).all(axis=1)
        if len(self.polygons) == 0 or not ok.any():
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        qi, ti = self.polygon_tree.query(shapely.points(pts[ok]), predicate="intersects")
        idx = np.flatnonzero(ok)
        order = np.lexsort((ti, qi))
        return idx[qi[order]].astype(np.int64), self.lane_ids[ti[order]]

    def get_lane_segments_containing_xy(self, x: float, y: float) -> list[int]:
        _, ids = self.get_lane_ids_containing_points(np.array([[x, y]], dtype=np.float64))
        return [int(i) for i in ids]

    def get_lane_ids_in_xy_bbox(self, x: float, y: float, radius_m: float) -> list[int]:
        """Lanes whose polygon intersects the square [x ± r] × [y ± r] (a Manhattan ball)."""
        if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(radius_m)) or radius_m < 0:
            raise InvalidQueryError(f"bad box query x={x} y={y} radius_m={radius_m}")
        if len(self.polygons) == 0:
            return []
        box = shapely.box(x - radius_m, y - radius_m, x + radius_m, y + radius_m)
        rows = self.polygon_tree.query(box, predicate="intersects")
        return [int(i) for i in self.lane_ids[np.sort(rows)]]

    def lane_rows_in_boxes(self, centers_xy: NDArrayFloat, radius_m: float) -> tuple[NDArrayInt, NDArrayInt]:
        """Pairs (query index, lane row) of the lanes whose polygon intersects each square
        [x ± r] × [y ± r] (one spatial-index query for all of them)."""
        c = as_points(centers_xy)[:, :2]
        if len(self.polygons) == 0 or len(c) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        if not (np.isfinite(c).all() and np.isfinite(radius_m)) or radius_m < 0:
            raise InvalidQueryError(
                f"bad box queries (radius_m={radius_m}, finite centres: {np.isfinite(c).all()})"
            )
        boxes = shapely.box(c[:, 0] - radius_m, c[:, 1] - radius_m, c[:, 0] + radius_m, c[:, 1] + radius_m)
        qi, ti = self.polygon_tree.query(boxes, predicate="intersects")
        return qi.astype(np.int64), ti.astype(np.int64)

    def get_lane_ids_in_boxes(
        self, centers_xy: NDArrayFloat, radius_m: float
    ) -> tuple[NDArrayInt, NDArrayInt]:
        """Batched :meth:`get_lane_ids_in_xy_bbox`: pairs (query index, lane id)."""
        c = as_points(centers_xy)[:, :2]
        if len(self.polygons) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        boxes = shapely.box(c[:, 0] - radius_m, c[:, 1] - radius_m, c[:, 0] + radius_m, c[:, 1] + radius_m)
        qi, ti = self.polygon_tree.query(boxes, predicate="intersects")
        return qi.astype(np.int64), self.lane_ids[ti]

    def get_semantic_label_of_lane(self, lane_id: int) -> LaneSemanticLabel:
        ls = self.lane(lane_id)
        return LaneSemanticLabel(
            lane_id=ls.id,
            is_intersection=ls.is_intersection,
            turn_direction=ls.turn_direction,
            has_traffic_control=ls.has_traffic_control,
            lane_type=ls.lane_type,
        )

    def lane_polygon_geometry(self, lane_id: int) -> shapely.Polygon:
        return self.polygons[self.row(lane_id)]


def _unit_rows(v: NDArrayFloat) -> NDArrayFloat:
    n = np.linalg.norm(v, axis=1, keepdims=True)
    out: NDArrayFloat = v / np.where(n > 0, n, 1.0)
    return out


def _polygons_from_rings(coords: NDArrayFloat, counts: NDArrayInt) -> NDArrayFloat:
    """Shapely polygons (object array) from concatenated ring coordinates, in one vectorised call."""
    ring_index = np.repeat(np.arange(len(counts)), counts)
    rings = shapely.linearrings(coords, indices=ring_index)
    polys: NDArrayFloat = shapely.polygons(rings)
    return polys
