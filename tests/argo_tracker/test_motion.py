"""ICP recovers a known rigid motion; the Kalman filter recovers a known velocity."""

from __future__ import annotations

import numpy as np

from argo_tracker.core.motion import icp_2d_batch, make_kalman_filter, predict, update


def _l_shape(rng: np.random.Generator) -> np.ndarray:
    side = np.c_[np.linspace(-2.25, 2.25, 40), np.full(40, -0.9)]
    rear = np.c_[np.full(16, -2.25), np.linspace(-0.9, 0.9, 16)]
    return np.concatenate([side, rear]) + rng.normal(0, 0.01, (56, 2))


def test_icp_recovers_known_motion_batched() -> None:
    rng = np.random.default_rng(0)
    motions = [(0.05, np.array([1.2, 0.3])), (-0.1, np.array([-0.5, 0.8])), (0.0, np.array([0.0, 0.0]))]
    src, dst = [], []
    for k, (yaw, t) in enumerate(motions):
        p = _l_shape(rng) + np.array([10.0 * k, 5.0])
        c, s = np.cos(yaw), np.sin(yaw)
        src.append(p)
        dst.append(p @ np.array([[c, -s], [s, c]]).T + t)
    # Seed with the centroid shift, as the tracker does.
    init = np.array([d.mean(0) - s_.mean(0) for s_, d in zip(src, dst)])
    res = icp_2d_batch(src, dst, init, iterations=20, max_points=64, max_correspondence_m=1.0)
    for k, (yaw, t) in enumerate(motions):
        assert abs(res.yaw_rad[k] - yaw) < 0.01
        np.testing.assert_allclose(res.translation_m[k], t, atol=0.05)
        assert res.rmse_m[k] < 0.05 and res.inlier_fraction[k] > 0.9


def test_kalman_cv_converges_to_velocity() -> None:
    v = np.array([8.0, -2.0])
    kf = make_kalman_filter(np.zeros(2), "cv")
    rng = np.random.default_rng(1)
    for k in range(1, 30):
        predict(kf, 0.1)
        pos = v * 0.1 * k + rng.normal(0, 0.1, 2)
        update(kf, pos, v + rng.normal(0, 0.3, 2) if k % 2 else None)
    np.testing.assert_allclose(kf.x[2:4], v, atol=0.4)
    np.testing.assert_allclose(kf.x[:2], v * 2.9, atol=0.3)


def test_static_model_keeps_zero_velocity() -> None:
    kf = make_kalman_filter(np.array([5.0, 5.0]), "static")
    for _ in range(10):
        predict(kf, 0.1)
        update(kf, np.array([5.1, 4.9]), None)
    assert np.all(kf.x[2:4] == 0.0)
    np.testing.assert_allclose(kf.x[:2], [5.1, 4.9], atol=0.05)


def test_batched_kalman_equals_filterpy_per_filter() -> None:
    """predict_batch / update_batch (the tracker's per-sweep path) give exactly filterpy's
    predict / update on each filter, with and without ICP velocities, cv and static models."""
    import copy

    from argo_tracker.core.motion import predict_batch, update_batch

    rng = np.random.default_rng(3)
    kfs = [
        make_kalman_filter(rng.normal(size=2) * 10, m, initial_velocity=rng.normal(size=2))
        for m in ("cv", "cv", "static", "cv")
    ]
    for kf in kfs:
        for _ in range(3):
            predict(kf, 0.1)
            update(kf, kf.x[:2] + rng.normal(size=2), rng.normal(size=2))
    one, batch = copy.deepcopy(kfs), copy.deepcopy(kfs)
    for kf in one:
        predict(kf, 0.15)
    predict_batch(batch, 0.15)
    xy, v = rng.normal(size=(4, 2)), rng.normal(size=(4, 2))
    has_v = np.array([True, False, True, True])
    for k, kf in enumerate(one):
        update(kf, xy[k], v[k] if has_v[k] else None)
    update_batch(batch, xy, v, has_v)
    for a, b in zip(one, batch):
        np.testing.assert_allclose(b.x, a.x, atol=1e-12)
        np.testing.assert_allclose(b.P, a.P, atol=1e-12)
    assert np.all(batch[2].x[2:] == 0.0)
