"""The forecasting data model shared by every method, the evaluation and the node.

Protocol (the official AV1 evaluation): the AGENT's 50 rows are split by index, the first
``OBS_LEN`` = 20 observed, the last ``PRED_LEN`` = 30 the future. Timestamps are irregular in
about half of the real sequences: they are kept (``timestamps_s``), never resampled for scoring.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from argo_common.core.typing import NDArrayFloat

OBS_LEN = 20
PRED_LEN = 30
SEQ_LEN = OBS_LEN + PRED_LEN
TIME_STEP_S = 0.1


@dataclass
class Track:
    """One object's observed positions (city frame) at its own timestamps (seconds)."""

    track_id: str
    object_type: str  # AGENT, AV or OTHERS (CSV) / an AV1 class name (live tracks)
    timestamps_s: NDArrayFloat  # (T,)
    xy: NDArrayFloat  # (T, 2)

    def __post_init__(self) -> None:
        self.timestamps_s = np.asarray(self.timestamps_s, dtype=np.float64).reshape(-1)
        self.xy = np.asarray(self.xy, dtype=np.float64).reshape(-1, 2)
        if self.xy.shape[0] != self.timestamps_s.shape[0]:
            raise ValueError(
                f"track {self.track_id}: {self.xy.shape[0]} positions, {self.timestamps_s.shape[0]} stamps"
            )


@dataclass
class ObservedScene:
    """What a forecaster may look at: the focal agent's past, its neighbours' past, the city.

    ``agent.xy`` holds the OBS_LEN observed points (or fewer for live tracks, at least 2).
    ``others`` are the other tracks restricted to timestamps <= the agent's last observation.
    ``future_timestamps_s`` are the times to forecast at (PRED_LEN values; 0.1 s steps when
    unknown, e.g. live).
    """

    seq_id: str
    city_name: str
    agent: Track
    others: list[Track] = field(default_factory=list)
    future_timestamps_s: NDArrayFloat | None = None


@dataclass
class Forecast:
    """K trajectories (K, PRED_LEN, 2) in the city frame, probabilities (K,) summing to 1,
    most probable first."""

    trajectories: NDArrayFloat
    probabilities: NDArrayFloat

    def __post_init__(self) -> None:
        self.trajectories = np.asarray(self.trajectories, dtype=np.float64)
        self.probabilities = np.asarray(self.probabilities, dtype=np.float64).reshape(-1)
        if self.trajectories.ndim != 3 or self.trajectories.shape[2] != 2:
            raise ValueError(f"trajectories must be (K, T, 2), got {self.trajectories.shape}")
        if self.probabilities.shape[0] != self.trajectories.shape[0]:
            raise ValueError("one probability per trajectory")

    def top_k(self, k: int) -> Forecast:
        order = np.argsort(-self.probabilities, kind="stable")[:k]
        p = self.probabilities[order]
        total = p.sum()
        return Forecast(
            self.trajectories[order], p / total if total > 0 else np.full(len(order), 1.0 / len(order))
        )


@dataclass
class Sequence:
    """A whole AV1 forecasting sequence: the scene to observe and the AGENT's ground truth."""

    scene: ObservedScene
    gt_future_xy: NDArrayFloat  # (PRED_LEN, 2)


class Forecaster(Protocol):
    """Every method (``--method NAME``) implements this."""

    name: str

    def predict(self, scene: ObservedScene, k: int) -> Forecast:
        """K forecasts for ``scene.agent``, PRED_LEN steps each."""
        ...
