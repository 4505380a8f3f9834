"""Physics baseline of the paper's Table 4: constant velocity."""

from __future__ import annotations

import numpy as np

from argo_forecaster.core.features import future_times_s, mean_velocity
from argo_forecaster.core.types import PRED_LEN, Forecast, ObservedScene


class ConstantVelocityForecaster:
    """``const_vel``: the agent keeps its mean observed velocity (total displacement over the
    observed 2 s divided by the elapsed time, so irregular stamps are honoured), forecast at the
    sequence's own future stamps (0.1 s steps when unknown).

    Unimodal: it returns one trajectory (probability 1) whatever K is; the metrics then score
    that one trajectory at every K.
    """

    name = "const_vel"

    def __init__(self, pred_len: int = PRED_LEN) -> None:
        self.pred_len = pred_len

    def predict(self, scene: ObservedScene, k: int) -> Forecast:
        agent = scene.agent
        v = mean_velocity(agent.timestamps_s, agent.xy)
        dt = future_times_s(scene, self.pred_len)
        traj = agent.xy[-1] + dt[:, None] * v[None, :]
        return Forecast(traj[None], np.ones(1))
