"""Trajectory features shared by the methods: the paper's normalisation and time handling.

The paper's map-free models normalise each trajectory so that it starts at the origin and its
last observed point lies on the +x axis (a translation, then a rotation about the origin).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from argo_common.core.typing import NDArrayFloat
from argo_forecaster.core.types import PRED_LEN, TIME_STEP_S, ObservedScene

#: Below this displacement (m) the heading of a trajectory is unknown: no rotation is applied.
MIN_HEADING_DISPLACEMENT_M = 1e-3


@dataclass(frozen=True)
class Normalization:
    """city -> local: ``local = (city - origin) @ R.T`` with R the rotation by ``-angle_rad``."""

    origin: NDArrayFloat  # (2,)
    angle_rad: float  # heading of (last observed - first observed) in the city frame

    @property
    def rotation(self) -> NDArrayFloat:
        """R (2, 2), city direction -> local direction."""
        c, s = np.cos(self.angle_rad), np.sin(self.angle_rad)
        return np.array([[c, s], [-s, c]])

    def to_local(self, xy: NDArrayFloat) -> NDArrayFloat:
        return (np.asarray(xy, dtype=np.float64) - self.origin) @ self.rotation.T

    def to_city(self, local_xy: NDArrayFloat) -> NDArrayFloat:
        return np.asarray(local_xy, dtype=np.float64) @ self.rotation + self.origin


def normalization_of(obs_xy: NDArrayFloat) -> Normalization:
    """The paper's normalisation for an observed (T, 2) trajectory: start at 0, end on +x."""
    obs_xy = np.asarray(obs_xy, dtype=np.float64)
    d = obs_xy[-1] - obs_xy[0]
    angle = float(np.arctan2(d[1], d[0])) if np.hypot(*d) > MIN_HEADING_DISPLACEMENT_M else 0.0
    return Normalization(origin=obs_xy[0].copy(), angle_rad=angle)


def normalize_batch(obs_xy: NDArrayFloat, *others: NDArrayFloat) -> tuple[NDArrayFloat, ...]:
    """Vectorised normalisation of (N, T, 2) observed trajectories (and of any (N, T', 2) arrays
    in the same frames, e.g. the futures). Returns (obs_local, *others_local, origins (N, 2),
    angles (N,))."""
    obs_xy = np.asarray(obs_xy, dtype=np.float64)
    origin = obs_xy[:, 0]
    d = obs_xy[:, -1] - origin
    angle = np.where(
        np.hypot(d[:, 0], d[:, 1]) > MIN_HEADING_DISPLACEMENT_M, np.arctan2(d[:, 1], d[:, 0]), 0.0
    )
    c, s = np.cos(angle), np.sin(angle)
    rot = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)  # (N, 2, 2)

    def apply(a: NDArrayFloat) -> NDArrayFloat:
        return np.einsum("ntj,nij->nti", np.asarray(a, dtype=np.float64) - origin[:, None], rot)

    return (apply(obs_xy), *(apply(o) for o in others), origin, angle)


def future_times_s(scene: ObservedScene, pred_len: int = PRED_LEN) -> NDArrayFloat:
    """(pred_len,) seconds after the last observation at which to forecast: the sequence's own
    future stamps when known (irregular in about half the CSVs), else 0.1 s steps."""
    t_last = float(scene.agent.timestamps_s[-1])
    ft = scene.future_timestamps_s
    if ft is not None and len(ft) == pred_len and np.all(np.isfinite(ft)) and ft[0] > t_last:
        return np.asarray(ft, dtype=np.float64) - t_last
    return TIME_STEP_S * np.arange(1, pred_len + 1, dtype=np.float64)


def mean_velocity(timestamps_s: NDArrayFloat, xy: NDArrayFloat) -> NDArrayFloat:
    """(2,) mean velocity over the observation (total displacement / elapsed time).

    Falls back to 0.1 s per step when the stamps do not increase."""
    xy = np.asarray(xy, dtype=np.float64)
    if xy.shape[0] < 2:
        return np.zeros(2)
    dt = float(timestamps_s[-1] - timestamps_s[0])
    if not np.isfinite(dt) or dt <= 1e-6:
        dt = TIME_STEP_S * (xy.shape[0] - 1)
    return (xy[-1] - xy[0]) / dt


def resample_uniform(
    timestamps_s: NDArrayFloat, xy: NDArrayFloat, n: int, step_s: float = TIME_STEP_S
) -> NDArrayFloat:
    """(n, 2) positions at ``t_last - (n-1-i) * step_s``: linear interpolation inside the
    history, extrapolation at the mean velocity before its first stamp. Live tracks (irregular
    or short histories) are brought to the OBS_LEN steps the methods expect this way."""
    t = np.asarray(timestamps_s, dtype=np.float64)
    xy = np.asarray(xy, dtype=np.float64)
    q = t[-1] - step_s * np.arange(n - 1, -1, -1)
    out = np.stack([np.interp(q, t, xy[:, 0]), np.interp(q, t, xy[:, 1])], axis=1)
    before = q < t[0]
    if before.any():
        out[before] = xy[0] + (q[before] - t[0])[:, None] * mean_velocity(t, xy)[None]
    return out


__all__ = [
    "Normalization", "future_times_s", "mean_velocity", "normalization_of", "normalize_batch",
    "resample_uniform",
]  # fmt: skip
