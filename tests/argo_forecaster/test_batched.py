"""The batched paths of ``best`` (features, mode selection, neighbour alignment, polylines) give
what the one-scene-at-a-time definitions give, whatever else is in the batch."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from learned_fixtures import lane_dataset, left_turn_lane, straight_lane

from argo_forecaster.core.learned.anchor_features import LaneAnchorHParams, batch_features
from argo_forecaster.core.learned.geometry import PolylineBatch, point_and_tangent_at, to_frenet
from argo_forecaster.core.learned.lane_anchor import select_modes, select_modes_batch
from argo_forecaster.core.learned.social import align_others, align_others_batch
from argo_forecaster.core.types import ObservedScene, Track


def _assert_same_features(batch: dict, single: list[dict]) -> None:
    for key, value in batch.items():
        stacked = np.concatenate([np.asarray(s[key]) for s in single], axis=0)
        np.testing.assert_allclose(
            np.asarray(value, dtype=float), stacked.astype(float), atol=1e-9, err_msg=key
        )


def test_polyline_batch_matches_the_single_line_functions() -> None:
    lines = [straight_lane(), left_turn_lane(), left_turn_lane(35.0)[::2]]
    batch = PolylineBatch(lines)
    rng = np.random.default_rng(3)
    pts = rng.uniform([-120.0, -10.0], [60.0, 80.0], (40, 2))
    a_b, o_b = batch.to_frenet(pts)
    q = rng.uniform(-30.0, 260.0, (len(lines), 25))
    pos_b, tan_b = batch.point_and_tangent_at(q)
    for i, ln in enumerate(lines):
        a, o = to_frenet(pts, ln)
        np.testing.assert_allclose(a_b[i], a, atol=1e-9)
        np.testing.assert_allclose(o_b[i], o, atol=1e-9)
        pos, tan = point_and_tangent_at(q[i], ln)
        np.testing.assert_allclose(pos_b[i], pos, atol=1e-9)
        np.testing.assert_allclose(tan_b[i], tan, atol=1e-9)


def test_windowed_projection_equals_the_full_one_inside_the_window_and_keeps_the_ends_infinite() -> None:
    lines = [straight_lane(), left_turn_lane()]
    batch = PolylineBatch(lines)
    # a history 30 m long ending at x = 10 on each line, a little off the centre
    s = np.linspace(-20.0, 10.0, 20)
    xy = np.stack([np.stack([s, np.full_like(s, 0.7)], 1)] * 2)
    a_full = np.stack([to_frenet(xy[i], ln)[0] for i, ln in enumerate(lines)])
    o_full = np.stack([to_frenet(xy[i], ln)[1] for i, ln in enumerate(lines)])
    a_ref = a_full[:, -1]
    a, o = batch.to_frenet_near(xy, a_ref, back_m=np.array([45.0, 45.0]), ahead_m=20.0)
    np.testing.assert_allclose(a, a_full, atol=1e-4)  # the windowed search runs in float32
    np.testing.assert_allclose(o, o_full, atol=1e-4)
    # before the first vertex (x = -100): the first segment still extends to infinity
    far = np.stack([np.stack([np.linspace(-130.0, -110.0, 5), np.zeros(5)], 1)] * 2)
    a2, _ = batch.to_frenet_near(far, np.array([-10.0, -10.0]), back_m=40.0, ahead_m=5.0)
    np.testing.assert_allclose(a2, np.tile(np.linspace(-30.0, -10.0, 5), (2, 1)), atol=1e-4)


def test_select_modes_batch_equals_per_scene_selection() -> None:
    rng = np.random.default_rng(0)
    traj = rng.normal(size=(12, 20, 30, 2)) * 8.0
    prob = rng.random((12, 20))
    prob[:, 15:] = 0.0  # masked lanes
    prob[4, 3:] = 0.0  # fewer valid proposals than K
    prob /= prob.sum(axis=1, keepdims=True)
    for k, cap in ((1, np.inf), (3, np.inf), (6, np.inf), (6, 10.0)):
        batch = select_modes_batch(traj, prob, k, 1.5, cap_m=cap)
        for i, fc in enumerate(batch):
            one = select_modes(traj[i], prob[i], k, 1.5, cap_m=cap)
            np.testing.assert_allclose(fc.trajectories, one.trajectories)
            np.testing.assert_allclose(fc.probabilities, one.probabilities)
    assert len(select_modes_batch(traj, prob, 6, 1.5)[4].probabilities) == 3


def _scene_with_others(rng: np.random.Generator, t0: float, n_others: int) -> ObservedScene:
    ts = t0 + 0.1 * np.arange(20) + rng.normal(0.0, 0.01, 20)
    agent = Track("a", "AGENT", ts, np.cumsum(rng.normal(1.0, 0.1, (20, 2)), axis=0))
    others = []
    for j in range(n_others):
        keep = np.sort(rng.choice(20, size=int(rng.integers(2, 20)), replace=False))
        jitter = rng.normal(0.0, 0.03, keep.size)  # some rows fall outside the 0.05 s tolerance
        others.append(Track(f"o{j}", "OTHERS", ts[keep] + jitter, rng.normal(0.0, 20.0, (keep.size, 2))))
    return ObservedScene("s", "PIT", agent, others)


def test_align_others_batch_equals_per_scene_alignment() -> None:
    rng = np.random.default_rng(5)
    scenes = [_scene_with_others(rng, t0, n) for t0, n in ((100.0, 3), (3.2e8, 0), (5.0, 7), (5.05, 1))]
    batch = align_others_batch(scenes)
    assert batch.shape == (4, 7, 20, 2)
    for i, sc in enumerate(scenes):
        one = align_others(sc)
        np.testing.assert_array_equal(np.isnan(batch[i, : len(sc.others)]), np.isnan(one))
        np.testing.assert_allclose(batch[i, : len(sc.others)], one)
        assert np.isnan(batch[i, len(sc.others) :]).all()


def test_features_of_a_batch_equal_each_scene_alone() -> None:
    hp = LaneAnchorHParams()
    seqs = lane_dataset(9, seed=2)
    scenes = [s.scene for s in seqs]
    lines = [[straight_lane(), left_turn_lane()]] * len(scenes)
    lines[3] = []  # off the lane graph: only the kinematic lanes
    lines[5] = [left_turn_lane()[:30]]
    for mirror in (False, True):
        batch = batch_features(scenes, lines, hp, mirror=mirror, chunk=4)
        single = [batch_features([sc], [ln], hp, mirror=mirror) for sc, ln in zip(scenes, lines, strict=True)]
        _assert_same_features(batch, single)
        assert not batch["lane_mask"][3, : hp.n_candidates].any() and batch["lane_mask"][3, -2:].all()
        assert batch["lane_mask"][5].sum() == 3
        assert (batch["anchors"][3, : hp.n_candidates] == 0).all()


def test_features_of_real_sequences_do_not_depend_on_the_batch(argoverse_data: Path) -> None:
    from argo_forecaster.core.data import load_split
    from argo_forecaster.core.learned.mapctx import candidate_centerlines
    from argo_map_server.core import ArgoverseMap

    amap = ArgoverseMap.load(argoverse_data / "av1" / "maps" / "centerlines")
    seqs = load_split(argoverse_data / "av1" / "forecasting" / "dev", "val")[:24]
    hp = LaneAnchorHParams()
    scenes = [s.scene for s in seqs]
    lines = [candidate_centerlines(amap, sc, hp.n_candidates) for sc in scenes]
    assert sum(len(ln) for ln in lines) > 2 * len(scenes)
    batch = batch_features(scenes, lines, hp, chunk=16)
    single = [batch_features([sc], [ln], hp) for sc, ln in zip(scenes, lines, strict=True)]
    _assert_same_features(batch, single)
    # the agent's own history in its current lane: the lane's arc length grows with its motion
    hist_a = batch["lane_feat"][:, 0, :20] * 20.0
    moving = np.linalg.norm(batch["hist"][:, -1, 2:4], axis=1) * 10.0 > 3.0
    assert moving.any()
    assert (np.diff(hist_a[moving], axis=1).mean(axis=1) > 0.1).all()
