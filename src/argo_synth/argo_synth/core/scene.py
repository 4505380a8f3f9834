"""Scenario data model: what moves where at every sweep time, in the city frame."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from argo_common.core.se3 import SE3
from argo_common.core.typing import NDArrayFloat, NDArrayInt
from argo_synth.core.mapview import SceneMap
from argo_synth.core.raycast import Cuboids

SWEEP_PERIOD_NS = 100_000_000  # 10 Hz


@dataclass(frozen=True)
class Frame:
    """One sweep time: the ego pose and every object's cuboid (city frame)."""

    timestamp_ns: int
    city_SE3_egovehicle: SE3
    track_ids: tuple[str, ...]
    label_classes: tuple[str, ...]
    boxes_city: Cuboids

    def __post_init__(self) -> None:
        if not (len(self.track_ids) == len(self.label_classes) == len(self.boxes_city)):
            raise ValueError(
                f"frame {self.timestamp_ns}: {len(self.track_ids)} ids, {len(self.label_classes)} classes, "
                f"{len(self.boxes_city)} boxes"
            )


@dataclass
class Scenario:
    """Every frame of one scene plus its map; ``kind`` is av2 | av1_csv | procedural."""

    name: str
    kind: str
    city_name: str
    source: str  # where it came from (path) or "procedural (seed N)"
    scene_map: SceneMap
    frames: list[Frame] = field(repr=False)
    ground_fallback_z_m: float = 0.0
    notes: dict[str, object] = field(default_factory=dict)

    @property
    def timestamps_ns(self) -> NDArrayInt:
        return np.array([f.timestamp_ns for f in self.frames], dtype=np.int64)

    def ego_xy(self) -> NDArrayFloat:
        return np.array([f.city_SE3_egovehicle.translation[:2] for f in self.frames]).reshape(-1, 2)

    def truncated(self, max_sweeps: int | None) -> Scenario:
        if max_sweeps is None or max_sweeps >= len(self.frames):
            return self
        return Scenario(
            self.name,
            self.kind,
            self.city_name,
            self.source,
            self.scene_map,
            self.frames[: max(int(max_sweeps), 0)],
            self.ground_fallback_z_m,
            dict(self.notes),
        )


def sweep_times_ns(t_first_ns: int, t_last_ns: int, period_ns: int = SWEEP_PERIOD_NS) -> NDArrayInt:
    """10 Hz sweep times from ``t_first_ns`` up to ``t_last_ns`` (inclusive)."""
    n = int((int(t_last_ns) - int(t_first_ns)) // period_ns) + 1
    return int(t_first_ns) + period_ns * np.arange(max(n, 0), dtype=np.int64)


def yaw_pose(xyz_m: NDArrayFloat, yaw_rad: float) -> SE3:
    return SE3(rotation=Rotation.from_euler("z", yaw_rad).as_matrix(), translation=np.asarray(xyz_m, float))
