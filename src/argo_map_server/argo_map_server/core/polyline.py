"""Vectorised polyline helpers: arc-length resampling, centerlines from boundaries, lane polygons."""

from __future__ import annotations

import numpy as np

from argo_common.core.typing import NDArrayFloat, NDArrayInt

#: Average lane widths reported in the Argoverse paper (used to hallucinate lane polygons).
CITY_LANE_WIDTH_M: dict[str, float] = {"MIA": 3.84, "PIT": 3.97}
DEFAULT_LANE_WIDTH_M = 3.9
#: av2-api ``interp_utils.NUM_CENTERLINE_INTERP_PTS``.
NUM_CENTERLINE_INTERP_PTS = 10


def lane_width_for_city(city_name: str) -> float:
    return CITY_LANE_WIDTH_M.get(city_name.upper(), DEFAULT_LANE_WIDTH_M)


def interp_arc(points: NDArrayFloat, num: int) -> NDArrayFloat:
    """Resample a polyline (M,D) to ``num`` points equally spaced in arc length (av2 ``interp_arc``)."""
    pts = np.asarray(points, dtype=np.float64)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 0])
    pts = pts[keep]
    if len(pts) < 2:
        return np.repeat(pts[:1], num, axis=0)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    targets = np.linspace(0.0, s[-1], num)
    out: NDArrayFloat = np.stack([np.interp(targets, s, pts[:, k]) for k in range(pts.shape[1])], axis=1)
    return out


def centerline_from_boundaries(
    left: NDArrayFloat, right: NDArrayFloat, num: int = NUM_CENTERLINE_INTERP_PTS
) -> NDArrayFloat:
    """Midpoint line of two lane boundaries after resampling both (av2 ``compute_midpoint_line``)."""
    return 0.5 * (interp_arc(left, num) + interp_arc(right, num))


def vertex_normals(polyline_xy: NDArrayFloat) -> NDArrayFloat:
    """Unit left normals at each vertex (average of the adjacent segment directions)."""
    xy = polyline_xy[:, :2]
    d = np.gradient(xy, axis=0) if len(xy) > 2 else np.repeat(np.diff(xy, axis=0), len(xy), axis=0)
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    d = d / np.where(norm > 0, norm, 1.0)
    out: NDArrayFloat = np.stack([-d[:, 1], d[:, 0]], axis=1)
    return out


def hallucinate_polygon(centerline: NDArrayFloat, width_m: float) -> NDArrayFloat:
    """Lane outline from a centerline and a lane width (argoverse-api ``centerline_to_polygon``).

    Offsets every vertex by half the width along its normal to the left and to the right and
    returns left boundary + reversed right boundary (P,2), first point not repeated.
    """
    xy = np.asarray(centerline, dtype=np.float64)[:, :2]
    n = vertex_normals(xy) * (0.5 * width_m)
    return np.concatenate([xy + n, (xy - n)[::-1]], axis=0)


def polylines_from_offsets(points: NDArrayFloat, offsets: NDArrayInt) -> list[NDArrayFloat]:
    return [points[offsets[i] : offsets[i + 1]] for i in range(len(offsets) - 1)]


def batch_vertex_normals(points: NDArrayFloat, offsets: NDArrayInt) -> NDArrayFloat:
    """Unit left normals at every vertex of many polylines stored as ``points[offsets[i]:offsets[i+1]]``.

    Central differences inside each polyline, one-sided at its ends (np.gradient per lane, vectorised).
    """
    xy = points[:, :2]
    n = len(xy)
    starts = np.asarray(offsets[:-1], dtype=np.int64)
    ends = np.asarray(offsets[1:], dtype=np.int64) - 1
    nxt = np.arange(1, n + 1)
    prv = np.arange(-1, n - 1)
    nxt[ends] = ends
    prv[starts] = starts
    nxt = np.minimum(nxt, n - 1)
    prv = np.maximum(prv, 0)
    d = xy[nxt] - xy[prv]
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    d = d / np.where(norm > 0, norm, 1.0)
    out: NDArrayFloat = np.stack([-d[:, 1], d[:, 0]], axis=1)
    return out


def batch_hallucinate_polygons(
    points: NDArrayFloat, offsets: NDArrayInt, width_m: float
) -> tuple[NDArrayFloat, NDArrayInt]:
    """:func:`hallucinate_polygon` for many centerlines at once.

    Returns ring coordinates (2·P, 2) and ring offsets (N+1,): ring i is left boundary then the
    reversed right boundary of centerline i.
    """
    xy = points[:, :2]
    nrm = batch_vertex_normals(xy, offsets) * (0.5 * width_m)
    left = xy + nrm
    right = xy - nrm
    counts = np.diff(offsets)
    lane_of_vertex = np.repeat(np.arange(len(counts)), counts)
    pos = np.arange(len(xy)) - np.asarray(offsets[:-1])[lane_of_vertex]
    ring_off: NDArrayInt = 2 * np.asarray(offsets, dtype=np.int64)
    out = np.empty((2 * len(xy), 2))
    out[ring_off[:-1][lane_of_vertex] + pos] = left
    # right boundary reversed: vertex k of lane i goes to ring position 2·n_i - 1 - k
    out[ring_off[:-1][lane_of_vertex] + 2 * counts[lane_of_vertex] - 1 - pos] = right
    return out, ring_off
