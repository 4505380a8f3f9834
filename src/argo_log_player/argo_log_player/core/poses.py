"""A timestamped trajectory of ``city_SE3_egovehicle`` with lookup at any time.

Translation is interpolated linearly and rotation by slerp (scipy ``Slerp``); lookups before the
first or after the last pose hold the end pose (no extrapolation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from argo_common.core.se3 import SE3, quat_wxyz_to_xyzw
from argo_common.core.typing import NDArrayFloat, NDArrayInt


@dataclass(frozen=True)
class PoseTrajectory:
    """Poses sorted by time: ``timestamps_ns`` (N,), ``quat_xyzw`` (N, 4), ``translation_m`` (N, 3)."""

    timestamps_ns: NDArrayInt
    quat_xyzw: NDArrayFloat
    translation_m: NDArrayFloat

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
        n = int(keep.sum())
        slerp = Slerp(self._rel_s(self.timestamps_ns), Rotation.from_quat(q[keep])) if n > 1 else None
        object.__setattr__(self, "_slerp", slerp)

    @classmethod
    def from_wxyz(
        cls, timestamps_ns: NDArrayInt, quat_wxyz: NDArrayFloat, translation_m: NDArrayFloat
    ) -> PoseTrajectory:
        return cls(
            np.asarray(timestamps_ns), quat_wxyz_to_xyzw(np.asarray(quat_wxyz)), np.asarray(translation_m)
        )

    def __len__(self) -> int:
        return int(self.timestamps_ns.shape[0])

    def _rel_s(self, ts: NDArrayInt) -> NDArrayFloat:
        # Relative to the first pose, so float64 keeps ns precision over hours.
        return np.asarray((np.asarray(ts, dtype=np.int64) - self.timestamps_ns[0]), dtype=np.float64) * 1e-9

    def interpolate(self, timestamps_ns: NDArrayInt) -> tuple[NDArrayFloat, NDArrayFloat]:
        """(quat_xyzw (M, 4), translation_m (M, 3)) at the given times (vectorised)."""
        ts = np.clip(
            np.asarray(timestamps_ns, dtype=np.int64).reshape(-1),
            self.timestamps_ns[0],
            self.timestamps_ns[-1],
        )
        if len(self) == 1:
            return np.repeat(self.quat_xyzw, ts.shape[0], axis=0), np.repeat(
                self.translation_m, ts.shape[0], axis=0
            )
        rel = self._rel_s(ts)
        rel_knots = self._rel_s(self.timestamps_ns)
        trans = np.stack([np.interp(rel, rel_knots, self.translation_m[:, i]) for i in range(3)], axis=1)
        quat = self._slerp(rel).as_quat()  # type: ignore[attr-defined]
        return np.asarray(quat, dtype=np.float64).reshape(-1, 4), trans

    def at(self, timestamp_ns: int) -> SE3:
        """``city_SE3_egovehicle`` at one time."""
        q, t = self.interpolate(np.array([timestamp_ns]))
        return SE3(rotation=Rotation.from_quat(q[0]).as_matrix(), translation=t[0])
