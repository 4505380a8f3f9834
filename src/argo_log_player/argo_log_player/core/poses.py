"""A timestamped trajectory of ``city_SE3_egovehicle`` with lookup at any time.

Translation is interpolated linearly and rotation by slerp: ``R_i · exp(f · log(R_i⁻¹ R_i+1))``
with the per-segment relative rotations precomputed once (scipy ``Rotation``), which equals
scipy's ``Slerp`` and costs one small rotation product per lookup instead of a Slerp evaluation
over every knot (~0.7 ms with 2,700 AV2 poses). Lookups at a recorded pose return it unchanged;
before the first or after the last pose the end pose is held (no extrapolation).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from argo_common.core.se3 import SE3, quat_wxyz_to_xyzw
from argo_common.core.typing import NDArrayFloat, NDArrayInt


@dataclass(frozen=True)
class PoseTrajectory:
    """Poses sorted by time: ``timestamps_ns`` (N,), ``quat_xyzw`` (N, 4), ``translation_m`` (N, 3)."""

    timestamps_ns: NDArrayInt
    quat_xyzw: NDArrayFloat
    translation_m: NDArrayFloat
    _rot: Rotation = field(init=False, repr=False, compare=False)
    _delta_rotvec: NDArrayFloat = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        ts = np.asarray(self.timestamps_ns, dtype=np.int64).reshape(-1)
        q = np.asarray(self.quat_xyzw, dtype=np.float64).reshape(-1, 4)
        t = np.asarray(self.translation_m, dtype=np.float64).reshape(-1, 3)
        if not (ts.shape[0] == q.shape[0] == t.shape[0]):
            raise ValueError(
                f"pose arrays disagree: {ts.shape[0]} stamps, {q.shape[0]} rotations, {t.shape[0]} translations"
            )
        if ts.shape[0] == 0:
            raise ValueError("a pose trajectory needs at least one pose")
        norms = np.linalg.norm(q, axis=1)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(t)) and np.all(norms > 1e-9)):
            raise ValueError("pose trajectory has non-finite values or zero quaternions")
        order = np.argsort(ts, kind="stable")
        ts, q, t = ts[order], q[order] / norms[order, None], t[order]
        keep = np.concatenate([[True], np.diff(ts) > 0])  # drop duplicate stamps
        object.__setattr__(self, "timestamps_ns", ts[keep])
        object.__setattr__(self, "quat_xyzw", q[keep])
        object.__setattr__(self, "translation_m", t[keep])
        rot = Rotation.from_quat(q[keep])
        object.__setattr__(self, "_rot", rot)
        delta = (rot[:-1].inv() * rot[1:]).as_rotvec() if len(rot) > 1 else np.zeros((0, 3))
        object.__setattr__(self, "_delta_rotvec", np.asarray(delta, dtype=np.float64).reshape(-1, 3))

    @classmethod
    def from_wxyz(
        cls, timestamps_ns: NDArrayInt, quat_wxyz: NDArrayFloat, translation_m: NDArrayFloat
    ) -> PoseTrajectory:
        return cls(
            np.asarray(timestamps_ns), quat_wxyz_to_xyzw(np.asarray(quat_wxyz)), np.asarray(translation_m)
        )

    def __len__(self) -> int:
        return int(self.timestamps_ns.shape[0])

    def interpolate(self, timestamps_ns: NDArrayInt) -> tuple[NDArrayFloat, NDArrayFloat]:
        """(quat_xyzw (M, 4), translation_m (M, 3)) at the given times (vectorised)."""
        knots = self.timestamps_ns
        ts = np.clip(np.asarray(timestamps_ns, dtype=np.int64).reshape(-1), knots[0], knots[-1])
        if len(self) == 1:
            return np.repeat(self.quat_xyzw, ts.shape[0], axis=0), np.repeat(
                self.translation_m, ts.shape[0], axis=0
            )
        i = np.clip(np.searchsorted(knots, ts, side="right") - 1, 0, len(self) - 2)
        f = (ts - knots[i]).astype(np.float64) / (knots[i + 1] - knots[i]).astype(np.float64)
        trans = self.translation_m[i] + f[:, None] * (self.translation_m[i + 1] - self.translation_m[i])
        quat = self.quat_xyzw[i].copy()  # exact at the knots (f == 0)
        between = f > 0
        if between.any():
            r = self._rot[i[between]] * Rotation.from_rotvec(
                f[between, None] * self._delta_rotvec[i[between]]
            )
            quat[between] = r.as_quat()
        return quat, trans

    def at(self, timestamp_ns: int) -> SE3:
        """``city_SE3_egovehicle`` at one time."""
        q, t = self.interpolate(np.array([timestamp_ns]))
        return SE3(rotation=Rotation.from_quat(q[0]).as_matrix(), translation=t[0])
