"""The paper's forecasting metrics (Table 4), computed as the official AV1 evaluation does.

Per sequence, for K forecasts (the K most probable; their probabilities renormalised to sum 1):

- ``minFDE``: the smallest final displacement error over the K trajectories;
- ``minADE``: the average displacement error of *that* trajectory (the one with the min FDE), not
  the smallest ADE;
- ``MR`` (miss rate): 1 when minFDE > ``miss_threshold_m`` (2.0 m);
- ``brier_minFDE``: minFDE + (1 - p)^2, p the probability of the min-FDE trajectory;
- ``DAC`` (driveable-area compliance): the share of the K trajectories whose every point lies in
  the driveable area.

The dataset figures are the means of the per-sequence values.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from argo_common.core.typing import NDArrayFloat
from argo_forecaster.core.types import Forecast

MISS_THRESHOLD_M = 2.0
METRIC_NAMES = ("minADE", "minFDE", "DAC", "MR", "brier_minFDE")

#: ``in_driveable(points (N, 2), city_name) -> (N,) bool``: the map's driveable-area test.
DriveableFn = Callable[[NDArrayFloat, str], np.ndarray]


def displacement_errors(trajectories: NDArrayFloat, gt: NDArrayFloat) -> NDArrayFloat:
    """(K, T) Euclidean errors of (K, T, 2) trajectories against the (T, 2) ground truth."""
    trajectories = np.asarray(trajectories, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    if trajectories.ndim != 3 or trajectories.shape[1:] != gt.shape:
        raise ValueError(f"trajectories {trajectories.shape} do not match ground truth {gt.shape}")
    return np.linalg.norm(trajectories - gt[None], axis=2)


def ade(trajectories: NDArrayFloat, gt: NDArrayFloat) -> NDArrayFloat:
    """(K,) average displacement error of each trajectory."""
    return displacement_errors(trajectories, gt).mean(axis=1)


def fde(trajectories: NDArrayFloat, gt: NDArrayFloat) -> NDArrayFloat:
    """(K,) final displacement error of each trajectory."""
    return displacement_errors(trajectories, gt)[:, -1]


def driveable_compliance(trajectories: NDArrayFloat, city_name: str, in_driveable: DriveableFn) -> float:
    """Share of the (K, T, 2) trajectories whose every point is in the driveable area."""
    k, t = trajectories.shape[:2]
    inside = np.asarray(in_driveable(trajectories.reshape(k * t, 2), city_name), dtype=bool)
    return float(inside.reshape(k, t).all(axis=1).mean())


@dataclass(frozen=True)
class SequenceScore:
    """The metrics of one sequence at one K (``dac`` is NaN without a map)."""

    min_ade: float
    min_fde: float
    brier_min_fde: float
    miss: bool
    dac: float
    best_index: int  # which of the top-K trajectories had the min FDE


def score_forecast(
    forecast: Forecast,
    gt_future_xy: NDArrayFloat,
    k: int,
    *,
    city_name: str = "",
    in_driveable: DriveableFn | None = None,
    miss_threshold_m: float = MISS_THRESHOLD_M,
) -> SequenceScore:
    """Score the ``k`` most probable trajectories of ``forecast`` against the ground truth."""
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    top = forecast.top_k(k)
    errors = displacement_errors(top.trajectories, gt_future_xy)
    finals = errors[:, -1]
    best = int(np.argmin(finals))
    min_fde = float(finals[best])
    dac = (
        driveable_compliance(top.trajectories, city_name, in_driveable)
        if in_driveable is not None
        else float("nan")
    )
    return SequenceScore(
        min_ade=float(errors[best].mean()),
        min_fde=min_fde,
        brier_min_fde=min_fde + (1.0 - float(top.probabilities[best])) ** 2,
        miss=min_fde > miss_threshold_m,
        dac=dac,
        best_index=best,
    )


def aggregate(scores: Iterable[SequenceScore]) -> dict[str, float]:
    """Dataset means: ``{"minADE", "minFDE", "DAC", "MR", "brier_minFDE"}`` (DAC NaN-aware)."""
    s = list(scores)
    if not s:
        return {name: float("nan") for name in METRIC_NAMES}
    dac = np.array([x.dac for x in s])
    return {
        "minADE": float(np.mean([x.min_ade for x in s])),
        "minFDE": float(np.mean([x.min_fde for x in s])),
        "DAC": float(np.nanmean(dac)) if np.isfinite(dac).any() else float("nan"),
        "MR": float(np.mean([x.miss for x in s])),
        "brier_minFDE": float(np.mean([x.brier_min_fde for x in s])),
    }


def evaluate_forecasts(
    forecasts: Mapping[str, Forecast],
    ground_truth: Mapping[str, NDArrayFloat],
    ks: Iterable[int] = (1, 3, 6),
    *,
    city_names: Mapping[str, str] | None = None,
    in_driveable: DriveableFn | None = None,
    miss_threshold_m: float = MISS_THRESHOLD_M,
) -> dict[str, dict[str, float]]:
    """``{str(k): {metric: mean}}`` over the sequences of ``ground_truth`` (all must be forecast)."""
    missing = set(ground_truth) - set(forecasts)
    if missing:
        raise KeyError(f"no forecast for {len(missing)} sequences, e.g. {sorted(missing)[:3]}")
    out: dict[str, dict[str, float]] = {}
    for k in ks:
        scores = [
            score_forecast(
                forecasts[sid],
                gt,
                k,
                city_name=(city_names or {}).get(sid, ""),
                in_driveable=in_driveable,
                miss_threshold_m=miss_threshold_m,
            )
            for sid, gt in ground_truth.items()
        ]
        out[str(k)] = aggregate(scores)
    return out


__all__ = [
    "METRIC_NAMES", "MISS_THRESHOLD_M", "DriveableFn", "SequenceScore", "ade", "aggregate",
    "displacement_errors", "driveable_compliance", "evaluate_forecasts", "fde", "score_forecast",
]  # fmt: skip
