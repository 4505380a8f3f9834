"""Map context for the learned methods: candidate centerlines through the map API.

Only one map call is used, ``get_candidate_centerlines_for_traj`` of
``argo_map_server.core.ArgoverseMap`` (or anything with the same signature, e.g. a client of
the map server's batched service); the curvilinear (a, o) frame is computed here
(:mod:`argo_forecaster.core.learned.geometry`) so it can be vectorised over candidates.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from argo_common.core.typing import NDArrayFloat
from argo_forecaster.core.learned.geometry import arc_lengths, dedup_polyline, to_frenet
from argo_forecaster.core.types import ObservedScene
from argo_map_server.core.errors import MapError


class CandidateCenterlineMap(Protocol):
    def get_candidate_centerlines_for_traj(
        self, traj_xy: NDArrayFloat, max_candidates: int = 6, **kwargs: Any
    ) -> list[NDArrayFloat]: ...


def candidate_centerlines(
    map_api: CandidateCenterlineMap, scene: ObservedScene, max_candidates: int, min_length_m: float = 1.0
) -> list[NDArrayFloat]:
    """The map's candidate centerlines (each (M, 2), city frame) for the scene's observed agent.

    Degenerate lines (fewer than 2 distinct vertices, shorter than ``min_length_m``) are
    dropped. A city the map does not know yields no candidates (the caller falls back to its
    map-free behaviour) rather than an error.
    """
    try:
        lines = map_api.get_candidate_centerlines_for_traj(
            scene.agent.xy, city_name=scene.city_name, max_candidates=max_candidates
        )
    except (MapError, LookupError, ValueError):
        return []
    out = []
    for cl in lines:
        pts = dedup_polyline(np.asarray(cl, dtype=np.float64))
        if pts.shape[0] >= 2 and arc_lengths(pts)[-1] >= min_length_m:
            out.append(pts)
    return out[:max_candidates]


def oracle_index(lines: list[NDArrayFloat], future_xy: NDArrayFloat) -> int:
    """Index of the candidate the ground-truth future follows best (least mean |offset|)."""
    costs = [float(np.mean(np.abs(to_frenet(future_xy, pts)[1]))) for pts in lines]
    return int(np.argmin(costs))
