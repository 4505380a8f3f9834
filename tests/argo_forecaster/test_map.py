"""Map-based methods: curvilinear frame, candidate centerlines, NN + map(prior) / (prune)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from argo_forecaster.core.data import load_sequence
from argo_forecaster.core.map_methods import CurvilinearIndex, MapPriorNearestNeighbourForecaster
from argo_forecaster.core.metrics import fde
from argo_forecaster.core.nn import TrajectoryIndex
from argo_forecaster.core.registry import get_forecaster
from argo_forecaster.core.types import ObservedScene, Sequence, Track
from argo_map_server.core.curvilinear import CurvilinearFrame, from_curvilinear, to_curvilinear

STRAIGHT = np.stack([np.linspace(-300.0, 400.0, 71), np.zeros(71)], axis=1)
_arc = np.linspace(0.0, np.pi / 2, 30)
LEFT_TURN = np.concatenate(
    [np.stack([np.linspace(-300.0, -10.0, 30), np.zeros(30)], axis=1),
     np.stack([20.0 * np.sin(_arc), 20.0 - 20.0 * np.cos(_arc)], axis=1),
     np.stack([np.full(30, 20.0), np.linspace(30.0, 300.0, 30)], axis=1)]
)  # fmt: skip


class FakeMap:
    """Two lanes sharing a straight approach: straight on, or a left turn (radius 20 m)."""

    city_names = ("PIT",)

    def __init__(self) -> None:
        self.lines = [STRAIGHT, LEFT_TURN]
        self.calls = 0

    def get_candidate_centerlines_for_traj(self, traj_xy, max_candidates=6, city_name=None):
        assert city_name == "PIT"
        self.calls += 1
        cost = [np.abs(to_curvilinear(traj_xy, cl)[1]).mean() for cl in self.lines]
        return [self.lines[i] for i in np.argsort(cost, kind="stable")][:max_candidates]

    def get_raster_layer_points_boolean(self, points, layer, city_name=None):
        assert layer == "driveable_area"
        d = np.min([np.abs(to_curvilinear(points, cl)[1]) for cl in self.lines], axis=0)
        return d < 3.0


def drive(line: np.ndarray, s0: float, v: float, o: float = 0.0) -> np.ndarray:
    s = s0 + v * 0.1 * np.arange(50)
    return from_curvilinear(s, np.full(50, o), line)


def make_seq(i: int, xy: np.ndarray) -> Sequence:
    t = 0.1 * np.arange(50)
    scene = ObservedScene(str(i), "PIT", Track("a", "AGENT", t[:20], xy[:20]), [], future_timestamps_s=t[20:])
    return Sequence(scene, xy[20:])


@pytest.fixture(scope="module")
def train() -> list[Sequence]:
    seqs = []
    for line in (STRAIGHT, LEFT_TURN):
        for v in np.linspace(4.0, 12.0, 9):
            for s0 in (50.0, 150.0, 250.0, 270.0, 280.0, 285.0):
                for o in (-0.5, 0.0, 0.5):
                    seqs.append(make_seq(len(seqs), drive(line, s0, v, o)))
    return seqs


def test_curvilinear_round_trip_on_a_bend() -> None:
    rng = np.random.default_rng(3)
    pts = LEFT_TURN[40] + rng.uniform(-4.0, 4.0, (200, 2))
    a, o = to_curvilinear(pts, LEFT_TURN)
    np.testing.assert_allclose(from_curvilinear(a, o, LEFT_TURN), pts, atol=1e-6)
    a0, o0 = CurvilinearFrame.from_centerline(STRAIGHT).to_curvilinear(np.array([[10.0, 2.0]]))
    assert (a0[0], o0[0]) == pytest.approx((310.0, 2.0))  # left of +x is positive


def test_map_prior_1g_follows_each_candidate(train: list[Sequence]) -> None:
    fake = FakeMap()
    index = CurvilinearIndex.from_sequences(train, fake, cache_dir=False)
    assert len(index) == len(train)
    f = MapPriorNearestNeighbourForecaster(index, fake, TrajectoryIndex.from_sequences(train), "one")
    truth_turn = drive(LEFT_TURN, 276.0, 8.3)  # turns during the future
    truth_straight = drive(STRAIGHT, 276.0, 8.3)
    query = make_seq(-1, truth_turn)
    fc = f.predict(query.scene, 2)
    assert fc.trajectories.shape == (2, 30, 2)
    assert fc.probabilities.sum() == pytest.approx(1.0)
    # one guess along each candidate: one forecast turns, the other goes straight on
    assert fde(fc.trajectories, truth_turn[20:]).min() < 1.0
    assert fde(fc.trajectories, truth_straight[20:]).min() < 1.0
    assert f.name == "nn_map_prior_1g"


def test_map_prior_mg_guesses_per_centerline(train: list[Sequence]) -> None:
    fake = FakeMap()
    index = CurvilinearIndex.from_sequences(train, fake, cache_dir=False)
    f = MapPriorNearestNeighbourForecaster(index, fake, TrajectoryIndex.from_sequences(train), "multi")
    query = make_seq(-1, drive(LEFT_TURN, 276.0, 8.3))
    assert f.n_centerlines(6) == 3 and f.n_centerlines(1) == 1
    fc = f.predict(query.scene, 6)  # the map has 2 candidates: 3 guesses on each
    assert fc.trajectories.shape == (6, 30, 2)
    ends = fc.trajectories[:, -1]
    assert (ends[:, 1] > 5.0).sum() == 3  # three along the turn (y grows)
    assert (np.abs(ends[:, 1]) < 1.0).sum() == 3  # three straight on


def test_map_prior_falls_back_off_map(train: list[Sequence]) -> None:
    class NoLanes(FakeMap):
        def get_candidate_centerlines_for_traj(self, traj_xy, max_candidates=6, city_name=None):
            return []

    fake = FakeMap()
    index = CurvilinearIndex.from_sequences(train, fake, cache_dir=False)
    f = MapPriorNearestNeighbourForecaster(index, NoLanes(), TrajectoryIndex.from_sequences(train), "one")
    seq = train[5]
    fc = f.predict(seq.scene, 3)
    np.testing.assert_allclose(fc.trajectories[0], seq.gt_future_xy, atol=1e-6)  # plain NN: itself


def test_registry_builds_map_methods(train: list[Sequence]) -> None:
    fake = FakeMap()
    for name in ("nn_map_prune", "nn_map_prior_mg", "nn_map_prior_1g"):
        f = get_forecaster(name, map=fake, train_data=train)
        fc = f.predict(train[3].scene, 6)
        assert fc.trajectories.shape == (6, 30, 2), name
        assert f.name == name


@pytest.fixture(scope="module")
def real_map(argoverse_data: Path):
    from argo_forecaster.evaluate import load_map

    return load_map(argoverse_data / "av1" / "maps" / "centerlines")


def test_candidates_contain_the_lane_the_ground_truth_follows(argoverse_data: Path, real_map) -> None:
    seq = load_sequence(argoverse_data / "av1" / "forecasting" / "sample" / "3700.csv")
    city = seq.scene.city_name
    cands = real_map.get_candidate_centerlines_with_ids(seq.scene.agent.xy, max_candidates=6, city_name=city)
    assert 1 <= len(cands) <= 6
    # the candidate the future follows best: within a lane half-width of it all along
    offsets = [float(np.abs(to_curvilinear(seq.gt_future_xy, cl)[1]).mean()) for _, cl in cands]
    best_ids, _ = cands[int(np.argmin(offsets))]
    assert min(offsets) < 1.0, offsets
    x, y = seq.gt_future_xy[-1]
    final_lanes = set(real_map.get_lane_segments_containing_xy(float(x), float(y), city_name=city))
    assert final_lanes & set(best_ids), (final_lanes, best_ids)
