"""Seeded static clutter: buildings and parked boxes off the road, poles by the kerb, cones on it.

Buildings and parked boxes stay outside the driveable area (corners, edge midpoints and centre are
checked), buildings also keep their centre outside the region of interest (5 m about the
driveable area); poles stand in the ROI band between the driveable edge and 5 m off it (so the ROI
filter keeps them and a detector must reject them); a few cones and barrels stand on the road,
away from the ego path, and are labelled ``ON_ROAD_OBSTACLE``. Buildings run along the nearest lane.
Nothing is placed over the ego path or over any position the scenario's objects occupy.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from argo_common.core.typing import NDArrayBool, NDArrayFloat
from argo_synth.core.mapview import SceneMap
from argo_synth.core.raycast import Cuboids

KIND_BUILDING, KIND_POLE, KIND_PARKED_BOX, KIND_OBSTACLE = 0, 1, 2, 3


@dataclass(frozen=True)
class ClutterConfig:
    radius_m: float = 150.0  # around the ego path
    buildings_per_km2: float = 2500.0
    poles_per_km2: float = 1500.0
    parked_boxes_per_km2: float = 500.0
    on_road_obstacles: int = 4
    max_items: int = 1500


@dataclass(frozen=True)
class Clutter:
    """Static boxes (city frame) with their kind, base reflectivity and, for obstacles, a label id."""

    boxes: Cuboids
    kind: np.ndarray = field(repr=False)  # (N,) int
    reflectivity: NDArrayFloat = field(repr=False)  # (N,)
    track_ids: tuple[str, ...] = ()  # one per KIND_OBSTACLE box, in order

    @property
    def labelled(self) -> np.ndarray:
        return np.flatnonzero(self.kind == KIND_OBSTACLE)


def _footprint_samples(xy: NDArrayFloat, yaw: NDArrayFloat, lw: NDArrayFloat) -> NDArrayFloat:
    """(N, 9, 2): centre, 4 corners and 4 edge midpoints of each rectangle."""
    sx = np.array([0, -1, -1, 1, 1, 0, 0, -1, 1], dtype=np.float64) * 0.5
    sy = np.array([0, -1, 1, -1, 1, -1, 1, 0, 0], dtype=np.float64) * 0.5
    lx = sx[None, :] * lw[:, 0:1]
    ly = sy[None, :] * lw[:, 1:2]
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    return np.stack([xy[:, 0:1] + c * lx - s * ly, xy[:, 1:2] + s * lx + c * ly], axis=-1)


def _clear_of(
    xy: NDArrayFloat, yaw: NDArrayFloat, lw: NDArrayFloat, tree: cKDTree | None, margin_m: float
) -> NDArrayBool:
    """(N,) True where no keep-clear point lies inside the rectangle grown by ``margin_m``."""
    ok = np.ones(xy.shape[0], dtype=bool)
    if tree is None or xy.shape[0] == 0:
        return ok
    radius = 0.5 * np.hypot(lw[:, 0], lw[:, 1]) + margin_m
    near = tree.query_ball_point(xy, radius)
    for i, idx in enumerate(near):
        if not idx:
            continue
        d = tree.data[idx] - xy[i]
        c, s = np.cos(yaw[i]), np.sin(yaw[i])
        along = np.abs(c * d[:, 0] + s * d[:, 1])
        across = np.abs(-s * d[:, 0] + c * d[:, 1])
        ok[i] = not np.any((along <= 0.5 * lw[i, 0] + margin_m) & (across <= 0.5 * lw[i, 1] + margin_m))
    return ok


def generate_clutter(
    scene_map: SceneMap,
    ego_xy: NDArrayFloat,
    rng: np.random.Generator,
    config: ClutterConfig | None = None,
    ground_z: object | None = None,
    keep_clear_xy: NDArrayFloat | None = None,
) -> Clutter:
    """Clutter around ``ego_xy`` (T,2). ``ground_z`` is a callable (N,2)->(N,) for the box bottoms.

    No clutter is placed over the ego path or over ``keep_clear_xy`` (every object position of the
    scenario), so the scene's real objects are never buried in a building or a pole.
    """
    cfg = config or ClutterConfig()
    path = np.asarray(ego_xy, dtype=np.float64).reshape(-1, 2)
    clear_pts = (
        path if keep_clear_xy is None else np.concatenate([path, np.asarray(keep_clear_xy).reshape(-1, 2)])
    )
    tree = cKDTree(clear_pts) if clear_pts.shape[0] else None
    lo = path.min(axis=0) - cfg.radius_m
    hi = path.max(axis=0) + cfg.radius_m
    area_km2 = float(np.prod(hi - lo)) * 1e-6

    def sample(n: int) -> NDArrayFloat:
        return lo + rng.random((n, 2)) * (hi - lo)

    parts: list[tuple[NDArrayFloat, NDArrayFloat, NDArrayFloat, int, NDArrayFloat]] = []

    def place(
        kind: int,
        n: int,
        lwh_lo: tuple[float, float, float],
        lwh_hi: tuple[float, float, float],
        refl: tuple[float, float],
    ) -> None:
        if n <= 0:
            return
        cand = 6 * n
        xy = sample(cand)
        lwh = np.asarray(lwh_lo) + rng.random((cand, 3)) * (np.asarray(lwh_hi) - np.asarray(lwh_lo))
        dirs, conf = scene_map.lane_direction(xy)
        yaw = np.where(conf > 0.05, np.arctan2(dirs[:, 1], dirs[:, 0]), rng.uniform(-np.pi, np.pi, cand))
        if kind == KIND_POLE:
            ok = scene_map.roi(xy) & ~scene_map.driveable(xy)
        else:
            fp = _footprint_samples(xy, yaw, lwh[:, :2])
            drv = scene_map.driveable(fp.reshape(-1, 2)).reshape(cand, -1)
            ok = np.asarray(~drv.any(axis=1), dtype=bool)
            if kind == KIND_BUILDING:
                ok &= ~scene_map.roi(xy)
        cand_idx = np.flatnonzero(ok)[: 2 * n]
        cand_idx = cand_idx[_clear_of(xy[cand_idx], yaw[cand_idx], lwh[cand_idx, :2], tree, 1.5)]
        idx = cand_idx[:n]
        parts.append((xy[idx], yaw[idx], lwh[idx], kind, rng.uniform(*refl, idx.size)))

    place(KIND_BUILDING, int(cfg.buildings_per_km2 * area_km2), (8, 6, 5), (30, 16, 18), (20, 70))
    place(KIND_POLE, int(cfg.poles_per_km2 * area_km2), (0.25, 0.25, 3), (0.4, 0.4, 9), (40, 100))
    place(KIND_PARKED_BOX, int(cfg.parked_boxes_per_km2 * area_km2), (2, 1.5, 1.2), (6, 2.5, 3), (15, 60))
    n_obs = cfg.on_road_obstacles
    if n_obs > 0:
        # On the road, 3–40 m off the ego path, not where the ego drives.
        near = path[rng.integers(0, path.shape[0], 40 * n_obs)] + rng.uniform(-40, 40, (40 * n_obs, 2))
        d_path = np.min(np.linalg.norm(near[:, None, :] - path[None, ::5, :], axis=-1), axis=1)
        ok = scene_map.driveable(near) & (d_path > 3.0)
        ok &= _clear_of(near, np.zeros(near.shape[0]), np.full((near.shape[0], 2), 0.6), tree, 1.5)
        idx = np.flatnonzero(ok)[:n_obs]
        lwh = np.array([0.4, 0.4, 0.7]) + rng.random((idx.size, 3)) * np.array([0.2, 0.2, 0.4])
        parts.append(
            (
                near[idx],
                rng.uniform(-np.pi, np.pi, idx.size),
                lwh,
                KIND_OBSTACLE,
                rng.uniform(60, 140, idx.size),
            )
        )
    xy = np.concatenate([p[0] for p in parts]) if parts else np.zeros((0, 2))
    yaw = np.concatenate([p[1] for p in parts]) if parts else np.zeros(0)
    lwh = np.concatenate([p[2] for p in parts]) if parts else np.ones((0, 3))
    kind = np.concatenate([np.full(p[0].shape[0], p[3]) for p in parts]) if parts else np.zeros(0, int)
    refl = np.concatenate([p[4] for p in parts]) if parts else np.zeros(0)
    xy, yaw, lwh, kind, refl = (
        xy[: cfg.max_items],
        yaw[: cfg.max_items],
        lwh[: cfg.max_items],
        kind[: cfg.max_items],
        refl[: cfg.max_items],
    )
    if callable(ground_z):
        z0 = np.asarray(ground_z(xy), dtype=np.float64)
    else:
        z0 = np.zeros(xy.shape[0])
    # Sink structures 0.3 m into the ground so slopes leave no gap under them; obstacles (labelled)
    # stand on the ground with their true size.
    sink = np.where(kind == KIND_OBSTACLE, 0.0, 0.3)
    centers = np.c_[xy, z0 - sink + 0.5 * (lwh[:, 2] + sink)]
    lwh = lwh + np.c_[np.zeros((lwh.shape[0], 2)), sink]
    boxes = Cuboids.from_yaw(centers, yaw, lwh) if xy.shape[0] else Cuboids.empty()
    n_lab = int(np.sum(kind == KIND_OBSTACLE))
    ids = tuple(str(uuid.UUID(bytes=rng.bytes(16), version=4)) for _ in range(n_lab))
    return Clutter(boxes, kind.astype(np.int64), refl, ids)
