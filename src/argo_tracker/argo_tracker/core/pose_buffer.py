"""A small time-indexed buffer of ``map_SE3_base`` poses (tf2_ros is not on PyPI): the node feeds
it from /tf and looks up the pose at each sweep's stamp, interpolating (slerp) between neighbours."""

from __future__ import annotations

import bisect

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from argo_common.core.se3 import SE3


class PoseBuffer:
    def __init__(self, max_age_ns: int = 10_000_000_000, max_len: int = 2000) -> None:
        self.max_age_ns = int(max_age_ns)
        self.max_len = int(max_len)
        self._ts: list[int] = []
        self._poses: list[SE3] = []

    def __len__(self) -> int:
        return len(self._ts)

    @property
    def latest_ns(self) -> int:
        return self._ts[-1] if self._ts else 0

    def clear(self) -> None:
        self._ts.clear()
        self._poses.clear()

    def add(self, timestamp_ns: int, pose: SE3) -> bool:
        """Insert a pose; a stamp older than the buffer's span by more than max_age clears it
        (a replay restarted). Returns True when the buffer was cleared."""
        ts = int(timestamp_ns)
        cleared = False
        if self._ts and ts < self._ts[-1] - self.max_age_ns:
            self.clear()
            cleared = True
        i = bisect.bisect_left(self._ts, ts)
        if i < len(self._ts) and self._ts[i] == ts:
            self._poses[i] = pose
        else:
            self._ts.insert(i, ts)
            self._poses.insert(i, pose)
        while len(self._ts) > self.max_len or (self._ts and self._ts[-1] - self._ts[0] > self.max_age_ns):
            self._ts.pop(0)
            self._poses.pop(0)
        return cleared

    def lookup(self, timestamp_ns: int, tolerance_ns: int = 100_000_000) -> SE3 | None:
        """The pose at ``timestamp_ns``: interpolated between neighbours, or the nearest one when
        within ``tolerance_ns`` (extrapolation beyond that returns None)."""
        if not self._ts:
            return None
        ts = int(timestamp_ns)
        i = bisect.bisect_left(self._ts, ts)
        if i < len(self._ts) and self._ts[i] == ts:
            return self._poses[i]
        if 0 < i < len(self._ts):
            t0, t1 = self._ts[i - 1], self._ts[i]
            p0, p1 = self._poses[i - 1], self._poses[i]
            a = (ts - t0) / (t1 - t0)
            rots = Rotation.from_matrix(np.stack([p0.rotation, p1.rotation]))
            rot = Slerp([0.0, 1.0], rots)([a]).as_matrix()[0]
            return SE3(rotation=rot, translation=(1 - a) * p0.translation + a * p1.translation)
        j = 0 if i == 0 else len(self._ts) - 1
        return self._poses[j] if abs(self._ts[j] - ts) <= tolerance_ns else None
