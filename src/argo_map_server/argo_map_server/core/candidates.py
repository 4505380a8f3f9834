"""Candidate centerlines for an observed trajectory (argoverse-api ``get_candidate_centerlines_for_traj``).

As in the forecasting baselines: lanes near the last observed point (a Manhattan box that doubles
until something is found), a lane-graph search forward (successors) and backward (predecessors)
for a distance that grows with the observed length, past × future sequences merged, sequences
contained in others removed, then ranked by how many observed points lie in their lane polygons
and by how well they align with the direction of travel.

Unlike the reference depth-first search, the search here is a breadth-first expansion with a path
budget per direction (beyond it, paths continue along their straightest child), only the pasts
that cover most of the observed track are merged with the futures, and merged sequences are capped
per start lane, so dense intersections cannot blow it up.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import chain

import numpy as np

from argo_common.core.typing import NDArrayFloat

from .city_map import CityMap
from .errors import InvalidQueryError


@dataclass(frozen=True)
class CandidateSearchConfig:
    """Bounds of the lane-graph search (reference values from argoverse-api's map_api)."""

    max_candidates: int = 6
    manhattan_threshold_m: float = 2.5
    max_search_radius_m: float = 50.0
    #: reference: front = 45 · (T + 1) / 10 m, back = 40 · (T + 4) / 10 m for T observed points
    dfs_threshold_front_scale: float = 45.0
    dfs_threshold_back_scale: float = 40.0
    #: None: use the scales above; otherwise fixed search distances in metres
    front_distance_m: float | None = None
    back_distance_m: float | None = None
    max_paths_front: int = 24
    max_paths_back: int = 6
    #: past paths kept per start lane (those covering most observed points), each × every future
    max_pasts_per_lane: int = 2
    max_sequences: int = 96
    #: drop candidates heading against the direction of travel (when any candidate does not)
    require_alignment: bool = True


@dataclass(frozen=True)
class Candidate:
    lane_ids: list[int]
    centerline: NDArrayFloat
    point_in_polygon_score: int
    alignment: float


#: lane-graph expansions memoised per map (live queries repeat the same lanes every tick)
EXPANSION_CACHE_SIZE = 20000


def _expand(
    city_map: CityMap, start: int, threshold_m: float, max_paths: int, backward: bool
) -> list[list[int]]:
    """Bounded breadth-first lane paths from ``start`` until ``threshold_m`` of lane length is covered.

    Paths list lanes in the search order (successors forward, predecessors backward); a path
    ends when its length reaches the threshold, when there is nowhere to go, or on a cycle.
    While fewer than ``max_paths`` paths exist every branch is followed; beyond that budget each
    open path continues only along its straightest child, so the work is at most
    ``max_paths × depth`` whatever the branching of the graph. Results are memoised on the map
    (a new list each call; the paths themselves must not be modified).
    """
    key = (start, threshold_m, max_paths, backward)
    memo = city_map._expansions
    hit = memo.get(key)
    if hit is not None:
        return list(hit)
    lanes = city_map.lane_segments
    length_of = city_map._length_of
    done: list[list[int]] = []
    frontier: list[tuple[list[int], float]] = [([start], 0.0)]
    while frontier:
        nxt: list[tuple[list[int], float]] = []
        for k, (path, dist) in enumerate(frontier):
            last = lanes[path[-1]]
            children = [
                c
                for c in (last.predecessors if backward else last.successors)
                if c in lanes and c not in path
            ]
            if dist >= threshold_m or not children:
                done.append(path)
                continue
            open_after = len(done) + len(nxt) + (len(frontier) - k - 1)
            if open_after + len(children) > max_paths:
                children = [city_map.straightest(path[-1], children, backward)]
            for c in children:
                nxt.append(([*path, c], dist + length_of[c]))
        frontier = nxt
    if len(memo) >= EXPANSION_CACHE_SIZE:
        memo.clear()
    memo[key] = done
    return list(done)


def lane_sequence_centerline(city_map: CityMap, lane_ids: list[int]) -> NDArrayFloat:
    """Concatenated 2D centerline of a lane sequence, junction points not repeated."""
    row_of = city_map._row_of
    rows = np.array([row_of[lid] for lid in lane_ids], dtype=np.int64)
    pts, off = city_map._cl_points, city_map._cl_offsets
    first, end = off[rows], off[rows + 1]
    if len(rows) > 1:
        gap = np.abs(pts[first[1:]] - pts[end[:-1] - 1])
        first[1:] += (gap < 1e-6).all(axis=1)
    lens = end - first
    # one gather: the vertex ranges [first, end) of every lane, back to back
    idx = np.arange(int(lens.sum())) + np.repeat(first - np.concatenate([[0], np.cumsum(lens)[:-1]]), lens)
    return pts[idx]


def _remove_contained(seqs: list[list[int]]) -> list[list[int]]:
    """Drop sequences whose lane set is a subset of another's (argoverse ``remove_overlapping_lane_seq``).

    Longest first, a sequence is dropped when a sequence before it contains it (containment is
    transitive, so this is the same as testing only the kept ones); vectorised with one
    membership matrix product.
    """
    if len(seqs) < 2:
        return list(seqs)
    rows = np.repeat(np.arange(len(seqs)), [len(sq) for sq in seqs])
    uniq, cols = np.unique(np.fromiter(chain.from_iterable(seqs), dtype=np.int64), return_inverse=True)
    member = np.zeros((len(seqs), len(uniq)), dtype=np.float32)
    member[rows, cols] = 1.0
    size = member.sum(axis=1)
    inside = (member @ member.T) >= size[:, None] - 0.5  # inside[i, j]: set(i) is a subset of set(j)
    order = sorted(range(len(seqs)), key=lambda i: -len(seqs[i]))
    pos = np.empty(len(seqs), dtype=np.int64)
    pos[order] = np.arange(len(seqs))
    dropped = (inside & (pos[None, :] < pos[:, None])).any(axis=1)
    return [sq for sq, d in zip(seqs, dropped.tolist(), strict=True) if not d]


def candidate_centerlines(
    city_map: CityMap, traj_xy: NDArrayFloat, config: CandidateSearchConfig | None = None
) -> list[Candidate]:
    """Ranked candidate centerlines (with their lane ids) for an observed trajectory (T,2)."""
    cfg = config or CandidateSearchConfig()
    traj = np.asarray(traj_xy, dtype=np.float64)
    if traj.ndim != 2 or traj.shape[1] < 2 or len(traj) == 0:
        raise InvalidQueryError(f"trajectory must be (T>=1, 2), got shape {traj.shape}")
    traj = traj[:, :2]
    traj = traj[np.isfinite(traj).all(axis=1)]
    if len(traj) == 0:
        raise InvalidQueryError("trajectory has no finite point")
    last = traj[-1]
    radius = cfg.manhattan_threshold_m
    start_lanes = city_map.get_lane_ids_in_xy_bbox(float(last[0]), float(last[1]), radius)
    while not start_lanes and radius < cfg.max_search_radius_m:
        radius *= 2.0
        start_lanes = city_map.get_lane_ids_in_xy_bbox(float(last[0]), float(last[1]), radius)
    if not start_lanes:
        return []
    n_obs = len(traj)
    front = cfg.front_distance_m
    if front is None:
        front = cfg.dfs_threshold_front_scale * (n_obs + 1) / 10.0
    back = cfg.back_distance_m
    if back is None:
        back = cfg.dfs_threshold_back_scale * (n_obs + 4) / 10.0

    # point-in-polygon bookkeeping: observed points (as a bitmask) inside each lane polygon
    pt_idx, lane_hit = city_map.get_lane_ids_containing_points(traj)
    points_of_lane: dict[int, int] = {}
    for p, lid in zip(pt_idx.tolist(), lane_hit.tolist(), strict=True):
        points_of_lane[lid] = points_of_lane.get(lid, 0) | (1 << p)

    def covered(lanes_seq: list[int]) -> int:
        m = 0
        for lid in lanes_seq:
            m |= points_of_lane.get(lid, 0)
        return m.bit_count()

    seqs: list[list[int]] = []
    seen: set[tuple[int, ...]] = set()
    start_of: dict[tuple[int, ...], int] = {}
    per_lane = max(1, cfg.max_sequences // len(start_lanes))
    for lane in start_lanes:
        futures = _expand(city_map, lane, front, cfg.max_paths_front, False)
        pasts = _expand(city_map, lane, back, cfg.max_paths_back, True)
        # the past only has to explain the observed track: keep the pasts covering most of it
        pasts.sort(key=lambda past: (-covered(past), -len(past)))
        n_lane = 0
        for past in pasts[: cfg.max_pasts_per_lane]:
            head = past[::-1]
            for fut in futures:
                seq = tuple(head + fut[1:])
                if seq not in seen and n_lane < per_lane:
                    seen.add(seq)
                    seqs.append(list(seq))
                    start_of[seq] = lane
                    n_lane += 1
    seqs = _remove_contained(seqs)
    starts = [start_of[tuple(s)] for s in seqs]

    heading = traj[-1] - traj[0]
    moving = float(np.linalg.norm(heading)) > 1.0
    # alignment of each start lane (the lane the agent is on now) with the direction of travel
    align_of: dict[int, float] = {lid: 0.0 for lid in start_lanes}
    if moving:
        rows = np.array([city_map.row(lid) for lid in start_lanes], dtype=np.int64)
        _, tangents = city_map.distance_to_lanes(np.repeat(last[None, :], len(rows), axis=0), rows)
        cos = tangents @ (heading / np.linalg.norm(heading))
        align_of = dict(zip(start_lanes, cos.tolist(), strict=True))
    ranked: list[tuple[int, float, list[int]]] = []
    for lanes_seq, start in zip(seqs, starts, strict=True):
        ranked.append((covered(lanes_seq), align_of[start], lanes_seq))
    if cfg.require_alignment and moving and any(al > 0 for _, al, _ in ranked):
        ranked = [r for r in ranked if r[1] > 0]
    ranked.sort(key=lambda r: (-r[0], -r[1]))
    return [
        Candidate(seq, lane_sequence_centerline(city_map, seq), score, al)
        for score, al, seq in ranked[: cfg.max_candidates]
    ]
