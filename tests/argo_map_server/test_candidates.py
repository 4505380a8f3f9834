"""Candidate centerlines: real AV1 forecasting sequences on the real centerline maps, and a bounded search."""

from __future__ import annotations

import itertools
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from argo_map_server.core import ArgoverseMap, CandidateSearchConfig, CityMap, LaneSegment, to_curvilinear
from argo_map_server.core.polyline import hallucinate_polygon


def _agents(data: Path, n: int) -> list[tuple[str, np.ndarray]]:
    files = sorted((data / "av1" / "forecasting" / "dev").glob("*.csv"))[:n]
    out = []
    for f in files:
        df = pd.read_csv(f)
        agent = df[df["OBJECT_TYPE"] == "AGENT"].sort_values("TIMESTAMP")
        out.append((str(agent["CITY_NAME"].iloc[0]), agent[["X", "Y"]].to_numpy()))
    return out


def test_candidates_cover_observed_and_future_on_real_sequences(
    centerline_map: ArgoverseMap, argoverse_data: Path
) -> None:
    seqs = _agents(argoverse_data, 60)
    covered_future = 0
    obs_offsets = []
    for city, xy in seqs:
        obs, fut = xy[:20], xy[20:]
        cands = centerline_map.get_candidate_centerlines_with_ids(obs, 6, city_name=city)
        assert 1 <= len(cands) <= 6
        lanes = centerline_map.lane_segments(city_name=city)
        for ids, cl in cands:
            # a candidate follows the lane graph: consecutive lanes are successors
            for a, b in itertools.pairwise(ids):
                assert b in lanes[a].successors
            assert cl.shape[1] == 2 and len(cl) >= 2
        # the best-ranked candidate is the lane the agent is on at the end of the observation
        # (earlier points may lie in the neighbouring lane: lane changes)
        _, o = to_curvilinear(obs, cands[0][1])
        assert abs(o[-1]) < 3.0
        obs_offsets.append(np.median(np.abs(o)))
        best_future = min(np.abs(to_curvilinear(fut, cl)[1]).mean() for _, cl in cands)
        covered_future += best_future < 2.0
    # argoverse's baseline reports the oracle centerline within a lane of the future for most
    assert covered_future / len(seqs) > 0.8
    assert np.median(obs_offsets) < 1.0
    centerlines = centerline_map.get_candidate_centerlines_for_traj(seqs[0][1][:20], 3, city_name=seqs[0][0])
    assert 1 <= len(centerlines) <= 3


def test_off_map_trajectory_gives_no_candidates(centerline_map: ArgoverseMap) -> None:
    far = np.array([[-1e5, -1e5], [-1e5 + 1.0, -1e5]])
    assert centerline_map.get_candidate_centerlines_for_traj(far, city_name="PIT") == []


def _lattice_city(levels: int, branching: int) -> CityMap:
    """A lane graph where every lane has ``branching`` successors: exponential path count."""
    lanes: dict[int, LaneSegment] = {}
    width = 3.9
    for lv in range(levels):
        for k in range(branching):
            lid = lv * branching + k
            y = k * width
            cl = np.array([[lv * 10.0, y], [lv * 10.0 + 10.0, y]])
            succ = [(lv + 1) * branching + j for j in range(branching)] if lv + 1 < levels else []
            pred = [(lv - 1) * branching + j for j in range(branching)] if lv > 0 else []
            lanes[lid] = LaneSegment(
                lid, cl, hallucinate_polygon(cl, width), predecessors=pred, successors=succ
            )
    return CityMap("TST", lanes, lane_width_m=width)


def test_search_is_bounded_on_exponential_graph() -> None:
    city = _lattice_city(levels=30, branching=4)  # 4**29 paths without a bound
    m = ArgoverseMap([city])
    obs = np.column_stack([np.linspace(100.0, 140.0, 20), np.full(20, 0.1)])
    cfg = CandidateSearchConfig(max_paths_front=24, max_paths_back=6, max_sequences=96)
    t0 = time.perf_counter()
    cands = m.get_candidate_centerlines_with_ids(obs, 6, config=cfg)
    elapsed = time.perf_counter() - t0
    assert 1 <= len(cands) <= 6
    assert elapsed < 2.0  # generous: the bound, not the speed, is under test (speed: bench/)
    ids, cl = cands[0]
    # ranked first: the lanes along y = 0 that hold the observed points
    assert all(lid % 4 == 0 for lid in ids if 10 <= lid // 4 <= 13)
    assert cl[:, 0].min() <= 100.0 and cl[:, 0].max() >= 140.0


def test_bad_trajectories() -> None:
    m = ArgoverseMap([_lattice_city(3, 1)])
    from argo_map_server.core import InvalidQueryError

    with pytest.raises(InvalidQueryError):
        m.get_candidate_centerlines_for_traj(np.zeros((0, 2)))
    with pytest.raises(InvalidQueryError, match="finite"):
        m.get_candidate_centerlines_for_traj(np.full((5, 2), np.nan))


def test_batched_candidates_equal_one_query_at_a_time(
    centerline_map: ArgoverseMap, argoverse_data: Path
) -> None:
    seqs = [(city, xy[:20]) for city, xy in _agents(argoverse_data, 40)]
    far = np.array([[-1e5, -1e5], [-1e5 + 1.0, -1e5]])  # off the map: no candidates, others unaffected
    parked = np.repeat(seqs[0][1][-1:], 20, axis=0)  # not moving: no alignment filter
    for city in sorted({c for c, _ in seqs}):
        trajs = [xy for c, xy in seqs if c == city] + [far, parked if seqs[0][0] == city else far]
        batch = centerline_map.get_candidate_centerlines_for_trajs(trajs, 6, city_name=city)
        assert len(batch) == len(trajs) and batch[-2] == []
        for traj, got in zip(trajs, batch, strict=True):
            one = centerline_map.get_candidate_centerlines_for_traj(traj, 6, city_name=city)
            assert len(got) == len(one)
            for a, b in zip(got, one, strict=True):
                np.testing.assert_array_equal(a, b)
        assert sum(len(b) > 0 for b in batch) >= len(trajs) - 2


def test_batched_candidates_reject_a_malformed_trajectory() -> None:
    m = ArgoverseMap([_lattice_city(3, 1)])
    from argo_map_server.core import InvalidQueryError

    ok = np.column_stack([np.linspace(1.0, 9.0, 20), np.zeros(20)])
    assert len(m.get_candidate_centerlines_for_trajs([ok, ok], 3)) == 2
    with pytest.raises(InvalidQueryError, match="finite"):
        m.get_candidate_centerlines_for_trajs([ok, np.full((5, 2), np.nan)], 3)
