"""Lane-graph paths of a hidden car: the centerline branches (straight, turns) it can follow.

A re-identification gate on a straight or lane-following prediction misses a car that turned in
an intersection while hidden. ``paths_ahead`` walks the lane graph from where the car was last
seen along every successor branch; ``path_predictions`` places the car on each branch at the
distance it travelled since, and measures births against those positions.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from argo_common.core.typing import NDArrayFloat

#: (xy (2,), heading direction (2,), length_m) -> polylines (M, 2) starting at xy's projection.
PathQuery = Callable[[NDArrayFloat, NDArrayFloat, float], list[NDArrayFloat]]


def project_onto_polyline(polyline: NDArrayFloat, xy: NDArrayFloat) -> tuple[NDArrayFloat, NDArrayFloat]:
    """(arc length (K,), distance (K,)) of the nearest point of ``polyline`` (M, 2) to each of
    ``xy`` (K, 2); one (K, M-1) pass over the segments."""
    a, b = polyline[:-1], polyline[1:]
    seg = b - a
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    arc0 = np.r_[0.0, np.cumsum(seg_len)[:-1]]
    rel = np.asarray(xy, dtype=np.float64).reshape(-1, 2)[:, None, :] - a[None]
    t = np.clip((rel * seg[None]).sum(-1) / np.maximum(seg_len**2, 1e-12), 0.0, 1.0)
    off = rel - t[..., None] * seg[None]
    d = np.hypot(off[..., 0], off[..., 1])
    k = np.argmin(d, axis=1)
    rows = np.arange(len(d))
    return arc0[k] + t[rows, k] * seg_len[k], d[rows, k]


def point_at_arc(polyline: NDArrayFloat, s: float) -> NDArrayFloat:
    """The point (2,) at arc length ``s`` along ``polyline`` (clamped to its ends)."""
    seg_len = np.hypot(*np.diff(polyline, axis=0).T)
    arc = np.r_[0.0, np.cumsum(seg_len)]
    return np.array([np.interp(s, arc, polyline[:, 0]), np.interp(s, arc, polyline[:, 1])])


def paths_ahead(
    centerlines: Mapping[int, NDArrayFloat],
    successors: Mapping[int, Sequence[int]],
    start_ids: Sequence[int],
    xy: NDArrayFloat,
    direction: NDArrayFloat,
    length_m: float,
    max_angle_deg: float = 45.0,
    max_paths: int = 16,
) -> list[NDArrayFloat]:
    """Polylines from ``xy`` along the start lanes that point along ``direction`` (within
    ``max_angle_deg`` at the projection of ``xy``), branching at every successor, each ending
    once it is ``length_m`` long (or the graph ends). A walk over lanes, not points."""
    u = np.asarray(direction, dtype=np.float64)[:2]
    u = u / max(float(np.hypot(u[0], u[1])), 1e-9)
    p = np.asarray(xy, dtype=np.float64)[:2]
    stack: list[tuple[NDArrayFloat, int, int]] = []
    for lane_id in start_ids:
        line = np.asarray(centerlines[lane_id], dtype=np.float64)[:, :2]
        seg = np.diff(line, axis=0)
        arc, _ = project_onto_polyline(line, p[None])
        cum = np.r_[0.0, np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))]
        k = int(np.clip(np.searchsorted(cum, arc[0], side="right") - 1, 0, len(seg) - 1))
        tangent = seg[k] / max(float(np.hypot(*seg[k])), 1e-9)
        if float(tangent @ u) < np.cos(np.deg2rad(max_angle_deg)):
            continue
        stack.append((np.vstack([point_at_arc(line, arc[0]), line[k + 1 :]]), int(lane_id), 0))
    out: list[NDArrayFloat] = []
    while stack and len(out) < max_paths:
        line, lane_id, depth = stack.pop()
        length = float(np.hypot(*np.diff(line, axis=0).T).sum())
        nxt = [s for s in successors.get(lane_id, ()) if s in centerlines]
        if length >= length_m or not nxt or depth >= 8:
            out.append(line)
            continue
        for s in nxt:
            ext = np.asarray(centerlines[s], dtype=np.float64)[:, :2]
            stack.append((np.vstack([line, ext[1:] if np.allclose(ext[0], line[-1]) else ext]), s, depth + 1))
    return [line for line in out if len(line) >= 2]


def path_predictions(
    paths: Sequence[NDArrayFloat], travelled_m: float, xy: NDArrayFloat
) -> tuple[NDArrayFloat, NDArrayFloat, NDArrayFloat]:
    """For K positions against P paths: (predicted point per path (P, 2) at ``travelled_m``,
    along-path error (P, K), distance from the path (P, K))."""
    pred = np.array([point_at_arc(line, travelled_m) for line in paths]).reshape(-1, 2)
    along = np.zeros((len(paths), len(xy)))
    lateral = np.zeros((len(paths), len(xy)))
    for n, line in enumerate(paths):  # a few branches per lost track
        arc, d = project_onto_polyline(line, xy)
        along[n], lateral[n] = np.abs(arc - travelled_m), d
    return pred, along, lateral
