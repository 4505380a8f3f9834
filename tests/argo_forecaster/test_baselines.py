"""const_vel and the paper's trajectory normalisation."""

from __future__ import annotations

import numpy as np
import pytest

from argo_forecaster.core.baselines import ConstantVelocityForecaster
from argo_forecaster.core.features import (
    future_times_s,
    normalization_of,
    normalize_batch,
    resample_uniform,
)
from argo_forecaster.core.registry import METHODS, get_forecaster
from argo_forecaster.core.types import ObservedScene, Track
from argo_forecaster.errors import MapRequiredError, ModelNotFoundError, UnknownMethodError


def straight_scene(irregular: bool) -> tuple[ObservedScene, np.ndarray]:
    rng = np.random.default_rng(0)
    steps = 0.1 + (rng.uniform(-0.03, 0.03, 49) if irregular else np.zeros(49))
    t = 1000.0 + np.concatenate([[0.0], np.cumsum(steps)])
    v = np.array([3.0, -4.0])  # 5 m/s
    xy = np.array([10.0, 20.0]) + (t - t[0])[:, None] * v
    agent = Track("a", "AGENT", t[:20], xy[:20])
    return ObservedScene("s", "PIT", agent, [], future_timestamps_s=t[20:]), xy[20:]


@pytest.mark.parametrize("irregular", [False, True])
def test_const_vel_exact_on_straight_constant_speed(irregular: bool) -> None:
    scene, future = straight_scene(irregular)
    fc = ConstantVelocityForecaster().predict(scene, 6)
    assert fc.trajectories.shape == (1, 30, 2)
    np.testing.assert_allclose(fc.trajectories[0], future, atol=1e-9)
    assert fc.probabilities.tolist() == [1.0]


def test_const_vel_without_future_stamps_uses_tenth_seconds() -> None:
    scene, _ = straight_scene(False)
    scene.future_timestamps_s = None
    np.testing.assert_allclose(future_times_s(scene), 0.1 * np.arange(1, 31))
    fc = ConstantVelocityForecaster().predict(scene, 1)
    np.testing.assert_allclose(fc.trajectories[0, -1] - scene.agent.xy[-1], [9.0, -12.0], atol=1e-9)


def test_normalisation_start_origin_last_on_plus_x() -> None:
    obs = np.array([[5.0, 5.0], [5.0, 6.0], [4.0, 8.0], [3.0, 9.0]])
    norm = normalization_of(obs)
    local = norm.to_local(obs)
    np.testing.assert_allclose(local[0], [0.0, 0.0], atol=1e-12)
    assert local[-1, 0] == pytest.approx(np.hypot(2.0, 4.0)) and local[-1, 1] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(norm.to_city(local), obs, atol=1e-12)
    fut = np.array([[2.0, 10.0], [1.0, 11.0]])
    obs_b, fut_b, origin, angle = normalize_batch(obs[None], fut[None])
    np.testing.assert_allclose(obs_b[0], local, atol=1e-12)
    np.testing.assert_allclose(fut_b[0], norm.to_local(fut), atol=1e-12)
    np.testing.assert_allclose(origin[0], obs[0])
    assert angle[0] == pytest.approx(norm.angle_rad)


def test_resample_uniform_extrapolates_short_history() -> None:
    t = np.array([0.0, 0.25, 0.5])
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])  # 4 m/s
    out = resample_uniform(t, xy, 20)
    np.testing.assert_allclose(out[-1], [2.0, 0.0])
    np.testing.assert_allclose(out[-2], [1.6, 0.0])
    np.testing.assert_allclose(out[0], [2.0 - 4.0 * 1.9, 0.0])


def test_registry_errors(tmp_path) -> None:
    assert METHODS == (
        "const_vel", "nn", "lstm", "lstm_social", "nn_map_prune", "nn_map_prior_mg",
        "nn_map_prior_1g", "lstm_map_prior_1g", "best",
    )  # fmt: skip
    with pytest.raises(UnknownMethodError, match="unknown forecasting method 'kalman'"):
        get_forecaster("kalman")
    with pytest.raises(MapRequiredError, match="nn_map_prune"):
        get_forecaster("nn_map_prune")
    with pytest.raises(ModelNotFoundError, match=r"model lstm .*" + str(tmp_path).replace("/", ".")):
        get_forecaster("lstm", models_dir=tmp_path)


def test_corrupt_learned_checkpoint_is_a_load_error(tmp_path) -> None:
    pytest.importorskip("torch")
    from argo_forecaster.errors import ModelLoadError

    (tmp_path / "lstm.pt").write_bytes(b"not a checkpoint")
    (tmp_path / "lstm.json").write_text('{"method": "lstm", "format_version": 1}')
    with pytest.raises(ModelLoadError, match=r"model lstm in .* cannot be loaded"):
        get_forecaster("lstm", models_dir=tmp_path)
