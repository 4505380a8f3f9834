"""Neighbour context of an observed scene, vectorised over neighbours and time steps.

``align_others`` puts every other track on the agent's observed timestamps; the paper's social
features (Chang et al. 2019, Sec. 5.2: "minimum distance to the objects in front and behind,
number of neighbours") follow the public baseline's definitions and thresholds
(jagjeet-singh/argoverse-forecasting ``utils/baseline_config.py``): a neighbour is within
50 m; an object is in front of / behind the agent when its offset from the agent's line of
travel is under 5 m; the default front/back distance is 100 m; tracks observed for fewer than
15 steps, or stationary (the 13th smallest step speed under 1 m/s), are ignored.
"""

from __future__ import annotations

import numpy as np

from argo_common.core.typing import NDArrayFloat
from argo_forecaster.core.types import ObservedScene

NEARBY_DISTANCE_THRESHOLD_M = 50.0
FRONT_OR_BACK_OFFSET_THRESHOLD_M = 5.0
DEFAULT_MIN_DIST_FRONT_AND_BACK_M = 100.0
EXIST_THRESHOLD_STEPS = 15
STATIONARY_THRESHOLD_INDEX = 13
VELOCITY_THRESHOLD_MPS = 1.0
TIME_MATCH_TOLERANCE_S = 0.05


def align_others(scene: ObservedScene, tolerance_s: float = TIME_MATCH_TOLERANCE_S) -> NDArrayFloat:
    """(N_others, T_obs, 2) positions of the other tracks at the agent's observed timestamps.

    A row is matched to the nearest agent timestamp when within ``tolerance_s`` (CSV rows share
    frame timestamps exactly; live tracks may not); unmatched entries are NaN. Vectorised over
    all rows of all tracks at once.
    """
    t_agent = scene.agent.timestamps_s
    n_t = t_agent.shape[0]
    out = np.full((len(scene.others), n_t, 2), np.nan)
    if not scene.others or n_t == 0:
        return out
    lengths = np.array([tr.timestamps_s.shape[0] for tr in scene.others])
    ts = np.concatenate([tr.timestamps_s for tr in scene.others])
    xy = np.concatenate([tr.xy for tr in scene.others])
    track = np.repeat(np.arange(len(scene.others)), lengths)
    j = np.clip(np.searchsorted(t_agent, ts), 1, max(n_t - 1, 1))
    j0 = np.clip(j - 1, 0, n_t - 1)
    j1 = np.clip(j, 0, n_t - 1)
    pick = np.where(np.abs(t_agent[j0] - ts) <= np.abs(t_agent[j1] - ts), j0, j1)
    ok = np.abs(t_agent[pick] - ts) <= tolerance_s
    out[track[ok], pick[ok]] = xy[ok]
    return out


def _pad_repeat(others: NDArrayFloat) -> NDArrayFloat:
    """Fill NaN gaps by repeating the nearest observed value (the baseline's "REPEAT" padding)."""
    out = others.copy()
    valid = np.isfinite(out[..., 0])  # (N, T)
    n, t = valid.shape
    idx = np.where(valid, np.arange(t)[None, :], -1)
    fwd = np.maximum.accumulate(idx, axis=1)  # last valid index at or before t
    idx_b = np.where(valid, np.arange(t)[None, :], t)
    bwd = np.minimum.accumulate(idx_b[:, ::-1], axis=1)[:, ::-1]  # first valid at or after t
    src = np.where(fwd >= 0, fwd, bwd)
    src = np.clip(src, 0, t - 1)
    rows = np.arange(n)[:, None]
    return out[rows, src]


def relevant_neighbours(others: NDArrayFloat, timestamps_s: NDArrayFloat) -> NDArrayFloat:
    """The aligned others kept by the baseline's existence and stationarity filters, padded."""
    if others.shape[0] == 0:
        return others
    exists = np.isfinite(others[..., 0]).sum(axis=1) >= EXIST_THRESHOLD_STEPS
    padded = _pad_repeat(others[exists])
    if padded.shape[0] == 0:
        return padded
    dt = np.maximum(np.diff(timestamps_s), 1e-3)
    speed = np.linalg.norm(np.diff(padded, axis=1), axis=-1) / dt[None, :]
    k = min(STATIONARY_THRESHOLD_INDEX, speed.shape[1] - 1)
    moving = np.sort(speed, axis=1)[:, k] >= VELOCITY_THRESHOLD_MPS
    return padded[moving]


def paper_social_features(agent_xy: NDArrayFloat, neighbours: NDArrayFloat) -> NDArrayFloat:
    """(T, 3): min distance to an object in front, behind (100 m when none), number of neighbours.

    ``agent_xy`` (T, 2); ``neighbours`` (N, T, 2) already filtered and padded. The direction of
    travel at step t is the agent's displacement from step t-1 (t = 0 uses step 0 -> 1).
    """
    t = agent_xy.shape[0]
    feats = np.empty((t, 3))
    feats[:, 0:2] = DEFAULT_MIN_DIST_FRONT_AND_BACK_M
    feats[:, 2] = 0.0
    if neighbours.shape[0] == 0 or t < 2:
        return feats
    d = np.diff(agent_xy, axis=0)
    d = np.concatenate([d[:1], d], axis=0)  # (T, 2)
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    u = np.where(norm > 1e-6, d / np.maximum(norm, 1e-6), np.array([1.0, 0.0]))
    rel = neighbours - agent_xy[None, :, :]  # (N, T, 2)
    dist = np.linalg.norm(rel, axis=-1)
    along = np.einsum("ntk,tk->nt", rel, u)
    offset = np.abs(u[None, :, 0] * rel[..., 1] - u[None, :, 1] * rel[..., 0])
    in_lane = offset < FRONT_OR_BACK_OFFSET_THRESHOLD_M
    front = np.where(in_lane & (along > 0), dist, np.inf).min(axis=0)
    back = np.where(in_lane & (along <= 0), dist, np.inf).min(axis=0)
    feats[:, 0] = np.minimum(front, DEFAULT_MIN_DIST_FRONT_AND_BACK_M)
    feats[:, 1] = np.minimum(back, DEFAULT_MIN_DIST_FRONT_AND_BACK_M)
    feats[:, 2] = (dist < NEARBY_DISTANCE_THRESHOLD_M).sum(axis=0)
    return feats


def scene_social_features(scene: ObservedScene) -> NDArrayFloat:
    """The paper's (T_obs, 3) social features of ``scene.agent``."""
    nb = relevant_neighbours(align_others(scene), scene.agent.timestamps_s)
    return paper_social_features(scene.agent.xy, nb)


def align_others_batch(
    scenes: list[ObservedScene], tolerance_s: float = TIME_MATCH_TOLERANCE_S
) -> NDArrayFloat:
    """(B, N_max, T_obs, 2): :func:`align_others` of each scene, padded with NaN tracks.

    All scenes share one sorted search: each scene's timestamps (relative to its first one)
    are shifted by ``scene index × span``, so a row can only land in its own scene's block.
    Every scene's agent must have the same number of observed points.
    """
    n_t = scenes[0].agent.timestamps_s.shape[0] if scenes else 0
    n_max = max((len(s.others) for s in scenes), default=0)
    out = np.full((len(scenes), n_max, n_t, 2), np.nan)
    if n_max == 0 or n_t == 0:
        return out
    t_agent = np.stack([s.agent.timestamps_s for s in scenes])  # (B, T)
    tracks = [(b, i, tr) for b, s in enumerate(scenes) for i, tr in enumerate(s.others)]
    lengths = np.array([tr.timestamps_s.shape[0] for _, _, tr in tracks])
    ts = np.concatenate([tr.timestamps_s for _, _, tr in tracks])
    xy = np.concatenate([tr.xy for _, _, tr in tracks])
    scene_of = np.repeat(np.array([b for b, _, _ in tracks]), lengths)
    slot_of = np.repeat(np.array([i for _, i, _ in tracks]), lengths)
    t0 = t_agent[:, :1]
    rel_agent = t_agent - t0
    span = float(rel_agent[:, -1].max()) + 4.0 * tolerance_s + 2.0
    keys = (rel_agent + span * np.arange(len(scenes))[:, None]).ravel()
    rel = np.clip(ts - t0[scene_of, 0], -1.0, span - 1.0)  # rows far outside cannot match anyway
    j = np.searchsorted(keys, rel + span * scene_of) - scene_of * n_t  # index within the scene
    j = np.clip(j, 1, max(n_t - 1, 1))
    j0 = np.clip(j - 1, 0, n_t - 1)
    j1 = np.clip(j, 0, n_t - 1)
    ta0, ta1 = t_agent[scene_of, j0], t_agent[scene_of, j1]
    pick = np.where(np.abs(ta0 - ts) <= np.abs(ta1 - ts), j0, j1)
    ok = np.abs(t_agent[scene_of, pick] - ts) <= tolerance_s
    out[scene_of[ok], slot_of[ok], pick[ok]] = xy[ok]
    return out
