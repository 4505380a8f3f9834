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

from argo_common.core.typing import NDArrayFloat, NDArrayInt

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
    links = city_map.predecessors_in_map if backward else city_map.successors_in_map
    length_of = city_map._length_of
    done: list[list[int]] = []
    frontier: list[tuple[list[int], float]] = [([start], 0.0)]
    while frontier:
        nxt: list[tuple[list[int], float]] = []
        for k, (path, dist) in enumerate(frontier):
            children = [c for c in links[path[-1]] if c not in path]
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


def lane_sequence_centerlines(city_map: CityMap, sequences: list[list[int]]) -> list[NDArrayFloat]:
    """Concatenated 2D centerlines of lane sequences (junction points not repeated), one gather for all."""
    if not sequences:
        return []
    row_of = city_map._row_of
    rows = np.array([row_of[lid] for sq in sequences for lid in sq], dtype=np.int64)
    n_lanes = np.array([len(sq) for sq in sequences])
    pts, off = city_map._cl_points, city_map._cl_offsets
    first, end = off[rows], off[rows + 1]
    # a lane's first vertex is dropped when it repeats the previous lane's last one (same sequence)
    same_seq = np.ones(len(rows), dtype=bool)
    same_seq[np.concatenate([[0], np.cumsum(n_lanes)[:-1]])] = False
    if len(rows) > 1:
        gap = np.abs(pts[first[1:]] - pts[end[:-1] - 1])
        first[1:] += same_seq[1:] & (gap < 1e-6).all(axis=1)
    lens = end - first
    idx = np.arange(int(lens.sum())) + np.repeat(first - np.concatenate([[0], np.cumsum(lens)[:-1]]), lens)
    seq_len = np.add.reduceat(lens, np.concatenate([[0], np.cumsum(n_lanes)[:-1]]))
    return np.split(pts[idx], np.cumsum(seq_len)[:-1])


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


def _clean_trajectory(traj_xy: NDArrayFloat) -> NDArrayFloat:
    traj = np.asarray(traj_xy, dtype=np.float64)
    if traj.ndim != 2 or traj.shape[1] < 2 or len(traj) == 0:
        raise InvalidQueryError(f"trajectory must be (T>=1, 2), got shape {traj.shape}")
    traj = traj[:, :2]
    traj = traj[np.isfinite(traj).all(axis=1)]
    if len(traj) == 0:
        raise InvalidQueryError("trajectory has no finite point")
    return traj


def candidate_centerlines(
    city_map: CityMap, traj_xy: NDArrayFloat, config: CandidateSearchConfig | None = None
) -> list[Candidate]:
    """Ranked candidate centerlines (with their lane ids) for an observed trajectory (T,2)."""
    return candidate_centerlines_batch(city_map, [_clean_trajectory(traj_xy)], config)[0]


def candidate_centerlines_batch(
    city_map: CityMap, trajs_xy: list[NDArrayFloat], config: CandidateSearchConfig | None = None
) -> list[list[Candidate]]:
    """:func:`candidate_centerlines` of several trajectories; the spatial queries (start lanes,
    points in lane polygons, alignment with the start lanes) are batched over all of them.

    A trajectory that is not (T, 2) with a finite point gets an InvalidQueryError for the batch.
    """
    cfg = config or CandidateSearchConfig()
    trajs = [_clean_trajectory(t) for t in trajs_xy]
    if not trajs:
        return []
    lasts = np.stack([t[-1] for t in trajs])
    # start lanes: a Manhattan box around the last point, doubled until something is found
    start_lanes: list[list[int]] = [[] for _ in trajs]
    pending = np.arange(len(trajs))
    radius = cfg.manhattan_threshold_m
    while True:
        qi, rows = city_map.lane_rows_in_boxes(lasts[pending], radius)
        order = np.lexsort((rows, qi))
        qi, ids = qi[order], city_map.lane_ids[rows[order]]
        found = np.zeros(len(pending), dtype=bool)
        for q, group in _groups(qi, ids):
            start_lanes[int(pending[q])] = group
            found[q] = True
        pending = pending[~found]
        if len(pending) == 0 or radius >= cfg.max_search_radius_m:
            break
        radius *= 2.0
    # observed points inside each lane polygon, one query for every trajectory
    offsets = np.concatenate([[0], np.cumsum([len(t) for t in trajs])])
    pt_idx, lane_hit = city_map.get_lane_ids_containing_points(np.concatenate(trajs))
    owner = np.searchsorted(offsets, pt_idx, side="right") - 1
    points_of_lane: list[dict[int, int]] = [{} for _ in trajs]
    for o, p, lid in zip(owner.tolist(), (pt_idx - offsets[owner]).tolist(), lane_hit.tolist(), strict=True):
        d = points_of_lane[o]
        d[lid] = d.get(lid, 0) | (1 << p)
    # alignment of each start lane with the direction of travel, one query for every pair
    headings = np.stack([t[-1] - t[0] for t in trajs])
    moving = np.linalg.norm(headings, axis=1) > 1.0
    align: list[dict[int, float]] = [{lid: 0.0 for lid in sl} for sl in start_lanes]
    pair_traj = [i for i, sl in enumerate(start_lanes) if moving[i] for _ in sl]
    if pair_traj:
        pair_rows = np.array(
            [city_map.row(lid) for i, sl in enumerate(start_lanes) if moving[i] for lid in sl], dtype=np.int64
        )
        pt = np.asarray(pair_traj)
        _, tangents = city_map.distance_to_lanes(lasts[pt], pair_rows)
        unit = headings[pt] / np.linalg.norm(headings[pt], axis=1, keepdims=True)
        cos = np.einsum("qd,qd->q", tangents, unit)
        for i, lid, c in zip(pair_traj, city_map.lane_ids[pair_rows].tolist(), cos.tolist(), strict=True):
            align[i][lid] = c
    return [
        _search(city_map, cfg, len(t), sl, pol, al, bool(mv)) if sl else []
        for t, sl, pol, al, mv in zip(trajs, start_lanes, points_of_lane, align, moving, strict=True)
    ]


def _groups(keys: NDArrayInt, values: NDArrayInt) -> list[tuple[int, list[int]]]:
    """(key, values) runs of a key-sorted pair list."""
    if len(keys) == 0:
        return []
    cut = np.flatnonzero(np.diff(keys)) + 1
    starts = np.concatenate([[0], cut])
    vals = values.tolist()
    ends = [*cut.tolist(), len(keys)]
    return [(int(keys[a]), [int(v) for v in vals[a:b]]) for a, b in zip(starts.tolist(), ends, strict=True)]


def _search(
    city_map: CityMap,
    cfg: CandidateSearchConfig,
    n_obs: int,
    start_lanes: list[int],
    points_of_lane: dict[int, int],
    align_of: dict[int, float],
    moving: bool,
) -> list[Candidate]:
    """The lane-graph part of the search for one trajectory (see the module docstring)."""
    front = cfg.front_distance_m
    if front is None:
        front = cfg.dfs_threshold_front_scale * (n_obs + 1) / 10.0
    back = cfg.back_distance_m
    if back is None:
        back = cfg.dfs_threshold_back_scale * (n_obs + 4) / 10.0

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
    ranked = [(covered(sq), align_of[start_of[tuple(sq)]], sq) for sq in seqs]
    if cfg.require_alignment and moving and any(al > 0 for _, al, _ in ranked):
        ranked = [r for r in ranked if r[1] > 0]
    ranked.sort(key=lambda r: (-r[0], -r[1]))
    ranked = ranked[: cfg.max_candidates]
    lines = lane_sequence_centerlines(city_map, [seq for _, _, seq in ranked])
    return [Candidate(seq, cl, score, al) for (score, al, seq), cl in zip(ranked, lines, strict=True)]
