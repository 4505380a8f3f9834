"""Forecasting metrics against hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest

from argo_forecaster.core.metrics import aggregate, evaluate_forecasts, score_forecast
from argo_forecaster.core.types import Forecast

GT = np.stack([np.arange(1.0, 31.0), np.zeros(30)], axis=1)


def two_modes() -> Forecast:
    a = GT + np.array([0.0, 1.0])  # ADE 1, FDE 1
    b = GT + np.array([0.0, -3.0])  # ADE 2.9167, FDE 0.5
    b[-1] = GT[-1] + np.array([0.0, -0.5])
    return Forecast(np.stack([a, b]), np.array([0.7, 0.3]))


def in_band(points: np.ndarray, city: str) -> np.ndarray:
    assert city == "PIT"
    return np.abs(points[:, 1]) < 2.0


def test_min_ade_uses_min_fde_trajectory() -> None:
    s = score_forecast(two_modes(), GT, 2, city_name="PIT", in_driveable=in_band)
    assert s.min_fde == pytest.approx(0.5)
    assert s.min_ade == pytest.approx((29 * 3.0 + 0.5) / 30)  # not the smaller ADE 1.0 of mode a
    assert s.best_index == 1
    assert s.brier_min_fde == pytest.approx(0.5 + (1 - 0.3) ** 2)
    assert s.dac == pytest.approx(0.5)  # mode b leaves the band
    assert not s.miss


def test_k1_takes_most_probable_and_renormalises() -> None:
    s = score_forecast(two_modes(), GT, 1, city_name="PIT", in_driveable=in_band)
    assert (s.min_fde, s.min_ade) == pytest.approx((1.0, 1.0))
    assert s.brier_min_fde == pytest.approx(1.0)  # p renormalised to 1 within the top 1
    assert s.dac == 1.0


@pytest.mark.parametrize(("final_error", "miss"), [(2.0, False), (2.01, True), (0.0, False)])
def test_miss_threshold(final_error: float, miss: bool) -> None:
    traj = GT.copy()
    traj[-1, 0] += final_error
    s = score_forecast(Forecast(traj[None], np.ones(1)), GT, 6)
    assert s.miss is miss
    assert np.isnan(s.dac)


def test_dataset_means() -> None:
    perfect = Forecast(GT[None], np.ones(1))
    far = Forecast((GT + np.array([0.0, 4.0]))[None], np.ones(1))
    out = evaluate_forecasts(
        {"a": perfect, "b": far, "c": two_modes()},
        {"a": GT, "b": GT, "c": GT},
        ks=(1, 6),
        city_names={"a": "PIT", "b": "PIT", "c": "PIT"},
        in_driveable=in_band,
    )
    assert out["1"]["minFDE"] == pytest.approx((0 + 4 + 1) / 3)
    assert out["1"]["MR"] == pytest.approx(1 / 3)
    assert out["6"]["minFDE"] == pytest.approx((0 + 4 + 0.5) / 3)
    assert out["6"]["DAC"] == pytest.approx((1 + 0 + 0.5) / 3)
    assert out["6"]["brier_minFDE"] == pytest.approx((0 + 4 + 0.5 + 0.49) / 3)
    with pytest.raises(KeyError, match="no forecast"):
        evaluate_forecasts({}, {"a": GT})
    assert np.isnan(aggregate([])["minFDE"])


def test_shape_mismatch_is_an_error() -> None:
    with pytest.raises(ValueError, match="do not match"):
        score_forecast(Forecast(np.zeros((1, 29, 2)), np.ones(1)), GT, 1)
