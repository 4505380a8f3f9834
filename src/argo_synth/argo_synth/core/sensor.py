"""The LiDAR model after the Argoverse paper: two roof-mounted 32-beam LiDARs (Velodyne VLP-32C).

Each sensor has a 40° vertical field of view (+15° … −25°, the VLP-32C table); the lower one is
mounted upside down, so in the egovehicle frame it covers −15° … +25°: together 50°, overlapping
30°. Both spin at 10 Hz with 0.2° azimuth steps (1800 firings a revolution), range 200 m.

Rays are built directly in the egovehicle frame (x forward, y left, z up). Only the mount
positions and the flip come from the calibration; the real mounts' tilts are below 0.2° and are
not modelled. Rendering a sweep as one instant is what a motion-compensated AV1 sweep shows.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from argo_common.core.typing import NDArrayFloat, NDArrayInt

# Velodyne VLP-32C vertical angles (degrees), sensor frame, lowest first.
VLP32C_ELEVATIONS_DEG: tuple[float, ...] = (
    -25.0,
    -15.639,
    -11.31,
    -8.843,
    -7.254,
    -6.148,
    -5.333,
    -4.667,
    -4.0,
    -3.667,
    -3.333,
    -3.0,
    -2.667,
    -2.333,
    -2.0,
    -1.667,
    -1.333,
    -1.0,
    -0.667,
    -0.333,
    0.0,
    0.333,
    0.667,
    1.0,
    1.333,
    1.667,
    2.333,
    3.333,
    4.667,
    7.0,
    10.333,
    15.0,
)

# Mounts of the AV1 calibration (vehicle_SE3_up_lidar_ / vehicle_SE3_down_lidar_ translations),
# used when no calibration file is given. z is above the egovehicle origin (rear axle, ~0.33 m
# above the ground in AV2 poses).
DEFAULT_UP_LIDAR_XYZ_M = (1.350, -0.004, 1.570)
DEFAULT_DOWN_LIDAR_XYZ_M = (1.350, -0.002, 1.477)
EGO_ORIGIN_HEIGHT_M = 0.33  # egovehicle origin above the ground (median over a real AV2 log)


@dataclass(frozen=True)
class LidarMount:
    """One spinning LiDAR: its position in the egovehicle frame and whether it is upside down."""

    name: str
    translation_m: tuple[float, float, float]
    flipped: bool
    azimuth_offset_deg: float = 0.0


@dataclass(frozen=True)
class SensorConfig:
    """Everything that shapes the simulated returns (defaults follow the paper and VLP-32C)."""

    mounts: tuple[LidarMount, ...] = (
        LidarMount("up_lidar", DEFAULT_UP_LIDAR_XYZ_M, flipped=False),
        LidarMount("down_lidar", DEFAULT_DOWN_LIDAR_XYZ_M, flipped=True, azimuth_offset_deg=0.1),
    )
    elevations_deg: tuple[float, ...] = VLP32C_ELEVATIONS_DEG
    azimuth_steps: int = 1800  # 0.2° at 10 Hz
    min_range_m: float = 1.0
    max_range_m: float = 200.0
    range_noise_std_m: float = 0.02  # VLP-32C: ±3 cm typical accuracy
    dropout_base: float = 0.02  # fraction of returns lost at any range
    dropout_far: float = 0.35  # extra fraction lost at max range (grows with (r / max)^2)
    intensity_noise: float = 3.0

    def __post_init__(self) -> None:
        if self.azimuth_steps < 8:
            raise ValueError(f"azimuth_steps must be >= 8, got {self.azimuth_steps}")
        if not 0.0 < self.min_range_m < self.max_range_m:
            raise ValueError(
                f"need 0 < min_range_m < max_range_m, got {self.min_range_m}, {self.max_range_m}"
            )
        if len(self.elevations_deg) == 0 or len(self.mounts) == 0:
            raise ValueError("a sensor needs at least one mount and one beam")

    @property
    def num_beams(self) -> int:
        return len(self.elevations_deg)

    @property
    def num_rays(self) -> int:
        return len(self.mounts) * self.num_beams * self.azimuth_steps

    @classmethod
    def from_av1_calibration(cls, path: str | Path, **overrides: object) -> SensorConfig:
        """Mount positions from an AV1 ``vehicle_calibration_info.json``."""
        p = Path(path)
        try:
            calib = json.loads(p.read_text())
            mounts = []
            for name, key, offset in (
                ("up_lidar", "vehicle_SE3_up_lidar_", 0.0),
                ("down_lidar", "vehicle_SE3_down_lidar_", 0.1),
            ):
                entry = calib[key]
                t = tuple(float(v) for v in entry["translation"])
                w, x, y, z = (float(v) for v in entry["rotation"]["coefficients"])
                # z axis of the sensor in the vehicle frame: R[2, 2] = 1 - 2(x² + y²) for a unit quaternion.
                n = w * w + x * x + y * y + z * z
                r22 = 1.0 - 2.0 * (x * x + y * y) / n
                mounts.append(
                    LidarMount(name, (t[0], t[1], t[2]), flipped=r22 < 0.0, azimuth_offset_deg=offset)
                )
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{p}: not a usable AV1 vehicle calibration ({exc})") from exc
        return cls(mounts=tuple(mounts), **overrides)  # type: ignore[arg-type]


@dataclass(frozen=True)
class RayBundle:
    """All rays of one revolution of every LiDAR, in the egovehicle frame.

    Ray ``r`` = ``(lidar * num_beams + beam) * azimuth_steps + azimuth_index``.
    """

    config: SensorConfig
    origins_m: NDArrayFloat = field(repr=False)  # (L, 3) one origin per LiDAR
    directions: NDArrayFloat = field(repr=False)  # (R, 3) unit vectors
    elevations_rad: NDArrayFloat = field(repr=False)  # (L, B) egovehicle-frame beam elevations
    azimuth0_rad: NDArrayFloat = field(repr=False)  # (L,) azimuth of index 0
    lidar_index: NDArrayInt = field(repr=False)  # (R,)
    laser_number: NDArrayInt = field(repr=False)  # (R,) 0..B-1, rank of the beam in its sensor

    @classmethod
    def build(cls, config: SensorConfig) -> RayBundle:
        n_l, n_b, n_a = len(config.mounts), config.num_beams, config.azimuth_steps
        sensor_el = np.radians(np.asarray(config.elevations_deg, dtype=np.float64))
        order = np.argsort(sensor_el, kind="stable")
        rank = np.empty(n_b, dtype=np.int64)
        rank[order] = np.arange(n_b)
        step = 2.0 * np.pi / n_a
        origins = np.array([m.translation_m for m in config.mounts], dtype=np.float64)
        elev = np.stack([-sensor_el if m.flipped else sensor_el for m in config.mounts])
        az0 = np.array([-np.pi + 0.5 * step + np.radians(m.azimuth_offset_deg) for m in config.mounts])
        az = az0[:, None] + step * np.arange(n_a)[None, :]  # (L, A)
        el = elev[:, :, None]  # (L, B, 1)
        azb = az[:, None, :]  # (L, 1, A)
        cos_el = np.cos(el)
        dirs = np.stack(
            np.broadcast_arrays(cos_el * np.cos(azb), cos_el * np.sin(azb), np.sin(el)), axis=-1
        ).reshape(-1, 3)
        lidar_index = np.repeat(np.arange(n_l), n_b * n_a)
        laser = np.tile(np.repeat(rank, n_a), n_l)
        return cls(config, origins, dirs, elev, az0, lidar_index, laser)

    @property
    def num_rays(self) -> int:
        return int(self.directions.shape[0])
