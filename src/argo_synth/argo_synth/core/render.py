"""One simulated sweep: rays vs ground and cuboids, nearest hit, noise, dropout, intensity."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from argo_common.core.se3 import SE3
from argo_common.core.typing import NDArrayFloat, NDArrayInt
from argo_synth.core.ground import GroundModel
from argo_synth.core.raycast import Cuboids, cast_boxes
from argo_synth.core.sensor import RayBundle

# The AV1 PLY record: float x, y, z; uchar intensity; ushort laser_number (15 bytes, packed).
AV1_POINT_DTYPE = np.dtype(
    [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "u1"), ("laser_number", "<u2")]
)

ASPHALT_REFLECTIVITY = 13.0
OFFROAD_REFLECTIVITY = 24.0


@dataclass(frozen=True)
class SweepResult:
    """Returns of one sweep in the egovehicle frame and what each one hit."""

    points: np.ndarray = field(repr=False)  # structured AV1_POINT_DTYPE (P,)
    hit_box: NDArrayInt = field(repr=False)  # (P,) index into the cuboids, -1 = ground
    box_counts: NDArrayInt = field(repr=False)  # (N,) returns on each cuboid
    ray_index: NDArrayInt = field(repr=False)  # (P,) which ray produced each return

    @property
    def num_points(self) -> int:
        return int(self.points.shape[0])


def render_sweep(
    rays: RayBundle,
    city_SE3_egovehicle: SE3,
    ground: GroundModel,
    boxes_ego: Cuboids,
    reflectivity: NDArrayFloat,
    rng: np.random.Generator,
) -> SweepResult:
    """Cast every ray of ``rays`` (egovehicle frame) at the ground and ``boxes_ego``.

    ``reflectivity`` (N,) is each box's base intensity (0..255 scale at normal incidence).
    """
    cfg = rays.config
    n_boxes = len(boxes_ego)
    refl = np.asarray(reflectivity, dtype=np.float64).reshape(-1)
    if refl.size != n_boxes:
        raise ValueError(f"reflectivity has {refl.size} values for {n_boxes} boxes")
    rot = city_SE3_egovehicle.rotation
    dirs_city = rays.directions @ rot.T
    n_per_lidar = cfg.num_beams * cfg.azimuth_steps
    t_ground = np.empty(rays.num_rays)
    for lidar in range(rays.origins_m.shape[0]):
        sl = slice(lidar * n_per_lidar, (lidar + 1) * n_per_lidar)
        o_city = rot @ rays.origins_m[lidar] + city_SE3_egovehicle.translation
        t_ground[sl] = ground.intersect(o_city, dirs_city[sl], cfg.max_range_m)
    hits = cast_boxes(rays, boxes_ego, cfg.min_range_m, cfg.max_range_m, range_limit_m=t_ground)
    use_box = hits.box >= 0
    t = np.where(use_box, hits.range_m, t_ground)
    ok = np.isfinite(t) & (t >= cfg.min_range_m) & (t <= cfg.max_range_m)
    ray = np.flatnonzero(ok)
    t = t[ray]
    box = np.where(use_box[ray], hits.box[ray], -1)
    # Dropout: a base rate plus weak far returns.
    p_drop = cfg.dropout_base + cfg.dropout_far * (t / cfg.max_range_m) ** 2
    keep = rng.random(ray.size) >= p_drop
    ray, t, box = ray[keep], t[keep], box[keep]
    d = rays.directions[ray]
    origin = rays.origins_m[rays.lidar_index[ray]]
    # Intensity: surface reflectivity × (Lambert-ish incidence) × range falloff, plus noise.
    on_box = box >= 0
    cos_inc = np.where(on_box, hits.cos_incidence[ray], np.abs(dirs_city[ray, 2]))
    t_noisy = t + rng.normal(0.0, cfg.range_noise_std_m, ray.size)
    xyz = origin + t_noisy[:, None] * d
    base = np.empty(ray.size)
    base[on_box] = refl[box[on_box]]
    ground_xy_city = (xyz[~on_box] @ rot.T + city_SE3_egovehicle.translation)[:, :2]
    base[~on_box] = np.where(ground.driveable_at(ground_xy_city), ASPHALT_REFLECTIVITY, OFFROAD_REFLECTIVITY)
    inten = base * (0.35 + 0.65 * np.sqrt(np.clip(cos_inc, 0.0, 1.0))) * (1.0 - 0.4 * t / cfg.max_range_m)
    inten = inten + rng.normal(0.0, cfg.intensity_noise, ray.size)
    pts = np.empty(ray.size, AV1_POINT_DTYPE)
    pts["x"], pts["y"], pts["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    pts["intensity"] = np.clip(np.rint(inten), 0, 255).astype(np.uint8)
    pts["laser_number"] = rays.laser_number[ray].astype(np.uint16)
    counts = np.bincount(box[on_box], minlength=n_boxes).astype(np.int64)
    return SweepResult(pts, box, counts, ray)
