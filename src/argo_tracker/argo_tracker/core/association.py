"""Step 5: Hungarian association of predicted tracks and detections on centroid distance."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from argo_common.core.typing import NDArrayBool, NDArrayFloat


@dataclass
class Association:
    matches: np.ndarray  # (M, 2) int: (track index, detection index)
    unmatched_tracks: np.ndarray  # (T - M,) int
    unmatched_detections: np.ndarray  # (D - M,) int
    distances_m: NDArrayFloat  # (M,) centroid distance of each match


def associate(
    track_xy: NDArrayFloat,
    detection_xy: NDArrayFloat,
    gate_m: float,
    penalty_m: NDArrayFloat | None = None,
    allowed: NDArrayBool | None = None,
) -> Association:
    """Minimum-total-distance one-to-one matching; pairs farther than ``gate_m`` (or, when given,
    not ``allowed`` (T, D)) never match. ``penalty_m`` (T,) is added to each track's distances
    in the assignment cost only (the gate and the returned distances are the plain ones).

    Gated pairs get a cost above any feasible assignment, so the solver never trades a feasible
    match for them; they are then removed from the result.
    """
    t = np.asarray(track_xy, dtype=np.float64).reshape(-1, 2)
    d = np.asarray(detection_xy, dtype=np.float64).reshape(-1, 2)
    if len(t) == 0 or len(d) == 0:
        return Association(
            np.zeros((0, 2), dtype=np.int64), np.arange(len(t)), np.arange(len(d)), np.zeros(0)
        )
    dist = cdist(t, d)
    feasible = dist <= gate_m
    if allowed is not None:
        feasible &= np.asarray(allowed, dtype=bool).reshape(feasible.shape)
    pen = np.zeros(len(t)) if penalty_m is None else np.asarray(penalty_m, dtype=np.float64).reshape(-1)
    big = (gate_m + float(pen.max(initial=0.0))) * (len(t) + len(d) + 1) + 1.0
    cost = np.where(feasible, dist + pen[:, None], big)
    rows, cols = linear_sum_assignment(cost)
    ok = feasible[rows, cols]
    rows, cols = rows[ok], cols[ok]
    unmatched_t = np.setdiff1d(np.arange(len(t)), rows)
    unmatched_d = np.setdiff1d(np.arange(len(d)), cols)
    return Association(
        np.stack([rows, cols], axis=1).astype(np.int64), unmatched_t, unmatched_d, dist[rows, cols]
    )
