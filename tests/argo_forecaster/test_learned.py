"""The learned methods: geometry, social features, LSTM overfitting, save/load, determinism, best."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from learned_fixtures import FakeMap, lane_dataset, lane_sequence, left_turn_lane

from argo_forecaster.core.learned import (
    LEARNED_METHOD_NAMES,
    ModelFormatError,
    ModelNotFoundError,
    load_learned_forecaster,
    save_learned_forecaster,
    train_learned_forecaster,
)
from argo_forecaster.core.learned.geometry import from_frame, from_frenet, paper_frame, to_frame, to_frenet
from argo_forecaster.core.learned.lane_anchor import select_modes
from argo_forecaster.core.learned.social import align_others, paper_social_features, scene_social_features
from argo_forecaster.core.types import OBS_LEN, PRED_LEN, ObservedScene, Track
from argo_forecaster.errors import MapRequiredError
from argo_forecaster.errors import ModelNotFoundError as PkgModelNotFoundError

# --- geometry ---------------------------------------------------------------------------------


def test_frenet_round_trip_on_a_curve_and_beyond_its_ends() -> None:
    line = left_turn_lane()  # straight to a = 100 m, a 20 m radius arc of 5° segments, straight
    rng = np.random.default_rng(1)
    straight = np.concatenate(
        [rng.uniform(0.0, 95.0, 100), rng.uniform(140.0, 200.0, 50), [-15.0, -3.0, 250.0]]
    )
    o = rng.uniform(-3.0, 3.0, straight.shape[0])
    a2, o2 = to_frenet(from_frenet(straight, o, line), line)
    np.testing.assert_allclose(a2, straight, atol=1e-6)
    np.testing.assert_allclose(o2, o, atol=1e-6)
    # on the arc, a polyline frame is exact up to |o| * (segment angle) along the line
    curve = rng.uniform(101.0, 130.0, 100)
    o = rng.uniform(-3.0, 3.0, curve.shape[0])
    a2, o2 = to_frenet(from_frenet(curve, o, line), line)
    np.testing.assert_allclose(a2, curve, atol=3.0 * np.deg2rad(5.0) + 1e-6)
    np.testing.assert_allclose(o2, o, atol=0.05)
    # left is positive: a point above the straight part has o > 0
    assert to_frenet(np.array([[-50.0, 2.0]]), line)[1][0] == pytest.approx(2.0)


def test_paper_frame_puts_start_at_origin_and_last_observed_on_positive_x() -> None:
    rng = np.random.default_rng(2)
    obs = np.cumsum(rng.normal(0, 1, (5, OBS_LEN, 2)), axis=1) + 100.0
    origin, angle = paper_frame(obs)
    local = to_frame(obs, origin, angle)
    np.testing.assert_allclose(local[:, 0], 0.0, atol=1e-9)
    np.testing.assert_allclose(local[:, -1, 1], 0.0, atol=1e-9)
    assert np.all(local[:, -1, 0] > 0)
    np.testing.assert_allclose(from_frame(local, origin, angle), obs, atol=1e-9)


# --- social features --------------------------------------------------------------------------


def _agent_along_x(n: int = OBS_LEN, speed: float = 10.0) -> Track:
    t = 0.1 * np.arange(n)
    return Track("a", "AGENT", t, np.stack([speed * t, np.zeros(n)], axis=1))


def test_social_features_front_back_and_neighbour_count() -> None:
    agent = _agent_along_x()
    t, ax = agent.timestamps_s, agent.xy[:, 0]
    moving = np.stack([np.zeros_like(t), np.zeros_like(t)], axis=1)
    front = Track(
        "f", "OTHERS", t, moving + np.stack([ax + 12.0, np.full_like(t, 1.0)], 1)
    )  # 1 m off the line
    back = Track("b", "OTHERS", t, np.stack([ax - 20.0, np.zeros_like(t)], 1))
    side = Track("s", "OTHERS", t, np.stack([ax, np.full_like(t, 8.0)], 1))  # beside: neither front nor back
    parked = Track("p", "OTHERS", t, np.tile([5.0, 0.0], (t.size, 1)))  # stationary: ignored
    short = Track("x", "OTHERS", t[:5], np.stack([ax[:5] + 3.0, np.zeros(5)], 1))  # < 15 steps: ignored
    scene = ObservedScene("s", "PIT", agent, [front, back, side, parked, short])
    feats = scene_social_features(scene)
    assert feats.shape == (OBS_LEN, 3)
    np.testing.assert_allclose(feats[:, 0], np.hypot(12.0, 1.0), atol=1e-9)
    np.testing.assert_allclose(feats[:, 1], 20.0, atol=1e-9)
    np.testing.assert_array_equal(feats[:, 2], 3)


def test_social_features_default_when_alone() -> None:
    feats = paper_social_features(_agent_along_x().xy, np.zeros((0, OBS_LEN, 2)))
    np.testing.assert_array_equal(feats[:, :2], 100.0)
    np.testing.assert_array_equal(feats[:, 2], 0)


def test_align_others_matches_timestamps_within_tolerance() -> None:
    agent = _agent_along_x(n=4)
    other = Track("o", "OTHERS", np.array([0.1 + 0.01, 0.3 + 0.2]), np.array([[1.0, 1.0], [2.0, 2.0]]))
    out = align_others(ObservedScene("s", "PIT", agent, [other]))
    assert out.shape == (1, 4, 2)
    np.testing.assert_allclose(out[0, 1], [1.0, 1.0])
    assert np.isnan(out[0, [0, 2, 3]]).all()  # 0.5 s is 0.2 s from 0.3 s: not matched


# --- the LSTMs --------------------------------------------------------------------------------


def _ade(forecaster, seqs, k: int = 1) -> float:  # type: ignore[no-untyped-def]
    fcs = forecaster.predict_batch([s.scene for s in seqs], k)
    return float(
        np.mean(
            [np.linalg.norm(f.trajectories[0] - s.gt_future_xy, axis=1).mean() for f, s in zip(fcs, seqs)]
        )
    )


def test_lstm_overfits_a_tiny_set() -> None:
    seqs = lane_dataset(6, seed=3)
    kw = {"seed": 0, "num_threads": 1, "batch_size": 6, "lr": 3e-2, "hidden_size": 32}
    barely = train_learned_forecaster("lstm", seqs, epochs=1, **kw)
    f = train_learned_forecaster("lstm", seqs, epochs=250, **kw)
    losses = f.fit_result.epoch_losses
    assert losses[-1] < 0.08 * losses[0]
    ade = _ade(f, seqs)
    assert ade < 1.25  # metres, on its own training set (straight on and left turns at 4-14 m/s)
    assert ade < 0.3 * _ade(barely, seqs)
    fc = f.predict(seqs[0].scene, 6)
    assert fc.trajectories.shape == (1, PRED_LEN, 2) and fc.probabilities.tolist() == [1.0]


def test_map_prior_lstm_one_guess_per_centerline_and_overfits() -> None:
    seqs = lane_dataset(6, seed=4)
    fake = FakeMap()
    f = train_learned_forecaster(
        "lstm_map_prior_1g",
        seqs,
        fake,
        seed=0,
        num_threads=1,
        epochs=200,
        batch_size=6,
        lr=3e-2,
        hidden_size=32,
    )
    fcs = f.predict_batch([s.scene for s in seqs], 6)
    for fc in fcs:
        assert fc.trajectories.shape == (2, PRED_LEN, 2)  # two candidate centerlines -> two guesses
        assert fc.probabilities.sum() == pytest.approx(1.0)
    min_fde = [
        np.min(np.linalg.norm(fc.trajectories[:, -1] - s.gt_future_xy[-1], axis=1))
        for fc, s in zip(fcs, seqs)
    ]
    assert np.mean(min_fde) < 1.0
    with pytest.raises(MapRequiredError):
        train_learned_forecaster("lstm_map_prior_1g", seqs, None, epochs=1)


# --- save / load / determinism ----------------------------------------------------------------


def test_save_load_round_trip_gives_identical_forecasts(tmp_path) -> None:  # type: ignore[no-untyped-def]
    seqs = lane_dataset(6, seed=5)
    fake = FakeMap()
    for name in LEARNED_METHOD_NAMES:
        f = train_learned_forecaster(name, seqs, fake, seed=0, num_threads=1, epochs=2)
        path = save_learned_forecaster(f, tmp_path, {"note": "test"})
        state = torch.load(path, weights_only=True)  # plain tensors only
        assert all(isinstance(v, torch.Tensor) for v in state.values())
        cfg = json.loads((tmp_path / f"{name}.json").read_text())
        assert cfg["method"] == name and cfg["training"] == {"note": "test"}
        g = load_learned_forecaster(name, tmp_path, fake)
        a = f.predict_batch([s.scene for s in seqs], 6)
        b = g.predict_batch([s.scene for s in seqs], 6)
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x.trajectories, y.trajectories)
            np.testing.assert_array_equal(x.probabilities, y.probabilities)


def test_training_is_deterministic_for_a_seed() -> None:
    flag_before = torch.are_deterministic_algorithms_enabled()
    seqs = lane_dataset(6, seed=6)
    fake = FakeMap()
    for name in ("lstm", "best"):
        a = train_learned_forecaster(name, seqs, fake, seed=7, num_threads=1, epochs=3)
        b = train_learned_forecaster(name, seqs, fake, seed=7, num_threads=1, epochs=3)
        c = train_learned_forecaster(name, seqs, fake, seed=8, num_threads=1, epochs=3)
        sa, sb, sc = a.net.state_dict(), b.net.state_dict(), c.net.state_dict()
        assert all(torch.equal(sa[k], sb[k]) for k in sa)
        assert not all(torch.equal(sa[k], sc[k]) for k in sa)
        assert a.fit_result.epoch_losses == b.fit_result.epoch_losses
    assert torch.are_deterministic_algorithms_enabled() == flag_before  # the global flag is restored


def test_missing_and_corrupt_models_raise_named_errors(tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ModelNotFoundError, match=r"lstm\.pt"):
        load_learned_forecaster("lstm", tmp_path)
    with pytest.raises(PkgModelNotFoundError):  # what the method registry catches
        load_learned_forecaster("lstm", tmp_path)
    f = train_learned_forecaster("lstm", lane_dataset(4), seed=0, num_threads=1, epochs=1)
    save_learned_forecaster(f, tmp_path)
    cfg_path = tmp_path / "lstm.json"
    cfg = json.loads(cfg_path.read_text())
    cfg["hparams"]["hidden_size"] = 99  # weights no longer fit
    cfg_path.write_text(json.dumps(cfg))
    with pytest.raises(ModelFormatError, match=r"lstm\.pt.*do not match"):
        load_learned_forecaster("lstm", tmp_path)
    cfg_path.write_text("{not json")
    with pytest.raises(ModelFormatError, match=r"lstm\.json"):
        load_learned_forecaster("lstm", tmp_path)
    with pytest.raises(MapRequiredError):
        load_learned_forecaster("best", tmp_path, None)


# --- best -------------------------------------------------------------------------------------


def test_best_learns_which_lane_and_speed_on_a_fake_map() -> None:
    """Straight-on or turn-left agents: once trained, the K=6 forecasts cover the true one."""
    train = lane_dataset(160, seed=10)
    test = lane_dataset(40, seed=11)
    f = train_learned_forecaster("best", train, FakeMap(), seed=0, num_threads=1, epochs=25, hidden=64)
    fcs = f.predict_batch([s.scene for s in test], 6)
    fde6 = np.array(
        [
            np.min(np.linalg.norm(fc.trajectories[:, -1] - s.gt_future_xy[-1], axis=1))
            for fc, s in zip(fcs, test)
        ]
    )
    fde1 = np.array([np.linalg.norm(fc.trajectories[0, -1] - s.gt_future_xy[-1]) for fc, s in zip(fcs, test)])
    for fc in fcs:
        assert fc.trajectories.shape == (6, PRED_LEN, 2)
        assert fc.probabilities.sum() == pytest.approx(1.0)
        assert np.all(np.diff(fc.probabilities) <= 1e-12)  # most probable first
    assert fde6.mean() < 1.0 and (fde6 > 2.0).mean() <= 0.05
    assert fde1.mean() < 2.5  # the top mode picks the right lane (the wrong one ends > 15 m away)


def test_best_uses_irregular_future_timestamps() -> None:
    """A constant-speed agent forecast at stretched future stamps moves proportionally further."""
    train = lane_dataset(60, seed=12)
    f = train_learned_forecaster("best", train, FakeMap(), seed=0, num_threads=1, epochs=10, hidden=32)
    s = lane_sequence("q", 10.0, False, -60.0)
    scene = s.scene
    last_t = scene.agent.timestamps_s[-1]
    stretched = ObservedScene(
        scene.seq_id, scene.city_name, scene.agent, scene.others, last_t + 0.2 * np.arange(1, PRED_LEN + 1)
    )
    d_regular = np.linalg.norm(f.predict(scene, 1).trajectories[0, -1] - scene.agent.xy[-1])
    d_stretched = np.linalg.norm(f.predict(stretched, 1).trajectories[0, -1] - scene.agent.xy[-1])
    assert d_stretched > 1.6 * d_regular


def test_select_modes_suppresses_near_duplicate_endpoints() -> None:
    ends = np.array([[0.0, 0.0], [0.5, 0.0], [5.0, 0.0], [10.0, 0.0]])
    traj = np.repeat(ends[:, None, :], PRED_LEN, axis=1)
    prob = np.array([0.4, 0.3, 0.2, 0.1])
    fc = select_modes(traj, prob, 2, nms_distance_m=1.5, method="nms")
    np.testing.assert_array_equal(fc.trajectories[:, -1], ends[[0, 2]])
    np.testing.assert_allclose(fc.probabilities, [0.4 / 0.6, 0.2 / 0.6])
    fc4 = select_modes(traj, prob, 4, nms_distance_m=1.5, method="nms")  # too few distinct: refilled
    assert fc4.trajectories.shape[0] == 4


def test_select_modes_minimises_expected_fde() -> None:
    """Two near-identical proposals (0.3 + 0.3) beat a single more probable one (0.4) as the
    single best guess; K=2 adds the far one and each mode gets the mass it stands for."""
    ends = np.array([[0.0, 0.0], [0.1, 0.0], [10.0, 0.0]])
    traj = np.repeat(ends[:, None, :], PRED_LEN, axis=1)
    prob = np.array([0.3, 0.3, 0.4])
    one = select_modes(traj, prob, 1, nms_distance_m=1.5)
    np.testing.assert_array_equal(one.trajectories[0, -1], [0.1, 0.0])  # the weighted medoid
    two = select_modes(traj, prob, 2, nms_distance_m=1.5)
    np.testing.assert_array_equal(two.trajectories[:, -1], [[0.1, 0.0], [10.0, 0.0]])
    np.testing.assert_allclose(two.probabilities, [0.6, 0.4])


def test_capped_selection_keeps_the_likely_modes_over_a_far_outlier() -> None:
    """Two likely endpoints 4 m apart (0.4 each) and an unlikely one 100 m away (0.2): the
    uncapped expected FDE spends the second of K=2 modes on the outlier, a 6 m cap keeps both
    likely ones (what minFDE and the miss rate reward)."""
    ends = np.array([[0.0, 0.0], [4.0, 0.0], [100.0, 0.0]])
    traj = np.repeat(ends[:, None, :], PRED_LEN, axis=1)
    prob = np.array([0.4, 0.4, 0.2])
    uncapped = select_modes(traj, prob, 2, nms_distance_m=1.5)
    assert sorted(uncapped.trajectories[:, -1, 0].tolist()) == [4.0, 100.0]
    capped = select_modes(traj, prob, 2, nms_distance_m=1.5, cap_m=6.0)
    assert sorted(capped.trajectories[:, -1, 0].tolist()) == [0.0, 4.0]
    np.testing.assert_allclose(sorted(capped.probabilities), [0.4, 0.6])  # the outlier's mass goes to x = 4


def test_live_tracks_with_short_irregular_histories_are_forecast() -> None:
    """The node hands over tracks with fewer than 20 points at their own stamps."""
    seqs = lane_dataset(4, seed=13)
    full = seqs[0].scene
    keep = np.array([0, 3, 7, 10, 12, 15, 18, 19])  # 8 points, irregular steps
    live = ObservedScene(
        "live",
        "PIT",
        Track("a", "VEHICLE", full.agent.timestamps_s[keep], full.agent.xy[keep]),
        full.others,
        None,  # live: no future stamps, 0.1 s steps
    )
    for name in LEARNED_METHOD_NAMES:
        f = train_learned_forecaster(name, seqs, FakeMap(), seed=0, num_threads=1, epochs=1)
        fc = f.predict(live, 6)
        assert fc.trajectories.shape[1:] == (PRED_LEN, 2) and np.isfinite(fc.trajectories).all()
        # forecasts start near the last observed point (within 3 s of travel at 14 m/s)
        assert np.linalg.norm(fc.trajectories[:, 0] - full.agent.xy[-1], axis=1).max() < 45.0
