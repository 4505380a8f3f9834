"""Rigid transforms and the one place that converts quaternion conventions.

Conventions: ROS orders quaternions (x, y, z, w); AV1 JSON and AV2 feather store (w, x, y, z).
Names follow av2-api: ``city_SE3_egovehicle`` maps egovehicle coordinates into the city frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from argo_common.core.typing import NDArrayFloat


def quat_wxyz_to_xyzw(q_wxyz: NDArrayFloat) -> NDArrayFloat:
    """(…, 4) scalar-first quaternions -> scalar-last (ROS / scipy order)."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def quat_xyzw_to_wxyz(q_xyzw: NDArrayFloat) -> NDArrayFloat:
    """(…, 4) scalar-last quaternions -> scalar-first (Argoverse order)."""
    q = np.asarray(q_xyzw, dtype=np.float64)
    return np.concatenate([q[..., 3:4], q[..., 0:3]], axis=-1)


def yaw_from_rotation(rotation: NDArrayFloat) -> NDArrayFloat | float:
    """Heading (rad) of the x axis of (…, 3, 3) rotation matrices, about +z."""
    r = np.asarray(rotation, dtype=np.float64)
    yaw = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    return float(yaw) if np.ndim(yaw) == 0 else yaw


def rotation_from_yaw(yaw_rad: float) -> NDArrayFloat:
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def wrap_angle(angle_rad: NDArrayFloat | float) -> NDArrayFloat | float:
    """Wrap to [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class SE3:
    """A rigid transform ``dst_SE3_src``: ``p_dst = R @ p_src + t``."""

    rotation: NDArrayFloat = field(default_factory=lambda: np.eye(3))
    translation: NDArrayFloat = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        r = np.asarray(self.rotation, dtype=np.float64)
        t = np.asarray(self.translation, dtype=np.float64).reshape(-1)
        if r.shape != (3, 3):
            raise ValueError(f"SE3 rotation must be 3x3, got {r.shape}")
        if t.shape != (3,):
            raise ValueError(f"SE3 translation must have 3 values, got {t.shape}")
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(t))):
            raise ValueError("SE3 has non-finite values")
        object.__setattr__(self, "rotation", r)
        object.__setattr__(self, "translation", t)

    @classmethod
    def from_quat_wxyz(cls, q_wxyz: NDArrayFloat, translation: NDArrayFloat) -> SE3:
        q = np.asarray(q_wxyz, dtype=np.float64)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
            raise ValueError(f"invalid quaternion (w, x, y, z): {q_wxyz!r}")
        rot = Rotation.from_quat(quat_wxyz_to_xyzw(q)).as_matrix()
        return cls(rotation=rot, translation=np.asarray(translation, dtype=np.float64))

    @classmethod
    def from_quat_xyzw(cls, q_xyzw: NDArrayFloat, translation: NDArrayFloat) -> SE3:
        return cls.from_quat_wxyz(quat_xyzw_to_wxyz(np.asarray(q_xyzw, dtype=np.float64)), translation)

    @classmethod
    def from_matrix(cls, matrix: NDArrayFloat) -> SE3:
        m = np.asarray(matrix, dtype=np.float64)
        return cls(rotation=m[:3, :3], translation=m[:3, 3])

    @property
    def quat_xyzw(self) -> NDArrayFloat:
        return np.asarray(Rotation.from_matrix(self.rotation).as_quat(), dtype=np.float64)

    @property
    def quat_wxyz(self) -> NDArrayFloat:
        return quat_xyzw_to_wxyz(self.quat_xyzw)

    @property
    def yaw_rad(self) -> float:
        return float(yaw_from_rotation(self.rotation))

    @property
    def matrix(self) -> NDArrayFloat:
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.translation
        return m

    def inverse(self) -> SE3:
        r_t = self.rotation.T
        return SE3(rotation=r_t, translation=-r_t @ self.translation)

    def compose(self, right: SE3) -> SE3:
        """``self ∘ right``: for a_SE3_b.compose(b_SE3_c) = a_SE3_c."""
        return SE3(
            rotation=self.rotation @ right.rotation,
            translation=self.rotation @ right.translation + self.translation,
        )

    def transform_points(self, points: NDArrayFloat) -> NDArrayFloat:
        """Apply to (N, 3) points (vectorised)."""
        p = np.asarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"points must be (N, 3), got {p.shape}")
        return p @ self.rotation.T + self.translation
