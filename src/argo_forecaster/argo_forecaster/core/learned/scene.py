"""Bring any observed scene to the fixed history the learned models were trained on."""

from __future__ import annotations

import numpy as np

from argo_forecaster.core.features import resample_uniform
from argo_forecaster.core.types import OBS_LEN, TIME_STEP_S, ObservedScene, Track


def fixed_length_scene(scene: ObservedScene, n: int = OBS_LEN) -> ObservedScene:
    """``scene`` itself when the agent has ``n`` observed points (the CSV protocol), else a copy
    whose agent history is resampled to ``n`` points 0.1 s apart ending at its last stamp
    (live tracks: shorter or irregular histories; see ``core.features.resample_uniform``)."""
    agent = scene.agent
    if agent.xy.shape[0] == n:
        return scene
    if agent.xy.shape[0] < 2:
        raise ValueError(f"{scene.seq_id}: agent {agent.track_id} needs at least 2 observed points")
    ts = agent.timestamps_s[-1] - TIME_STEP_S * np.arange(n - 1, -1, -1)
    xy = resample_uniform(agent.timestamps_s, agent.xy, n)
    return ObservedScene(
        seq_id=scene.seq_id,
        city_name=scene.city_name,
        agent=Track(agent.track_id, agent.object_type, ts, xy),
        others=scene.others,
        future_timestamps_s=scene.future_timestamps_s,
    )
