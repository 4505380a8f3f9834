"""Hungarian association: optimal (not greedy) one-to-one matching, gate respected."""

from __future__ import annotations

import numpy as np

from argo_tracker.core.association import associate


def test_hungarian_beats_greedy() -> None:
    # Greedy would give track 0 -> det 0 (0.9 m) and leave track 1 with det 1 (3.0 m > gate).
    tracks = np.array([[0.0, 0.0], [1.8, 0.0]])
    dets = np.array([[0.9, 0.0], [-1.0, 0.0]])
    a = associate(tracks, dets, gate_m=2.0)
    assert sorted(map(tuple, a.matches.tolist())) == [(0, 1), (1, 0)]
    np.testing.assert_allclose(sorted(a.distances_m), [0.9, 1.0])
    assert len(a.unmatched_tracks) == 0 and len(a.unmatched_detections) == 0


def test_gate_and_unmatched() -> None:
    tracks = np.array([[0.0, 0.0], [50.0, 0.0]])
    dets = np.array([[0.5, 0.0], [20.0, 0.0], [52.6, 0.0]])
    a = associate(tracks, dets, gate_m=2.5)
    assert a.matches.tolist() == [[0, 0]]
    assert a.unmatched_tracks.tolist() == [1]  # 2.6 m away: outside the gate
    assert a.unmatched_detections.tolist() == [1, 2]


def test_empty_inputs() -> None:
    a = associate(np.zeros((0, 2)), np.ones((3, 2)), 2.0)
    assert a.matches.shape == (0, 2) and a.unmatched_detections.tolist() == [0, 1, 2]
    b = associate(np.ones((2, 2)), np.zeros((0, 2)), 2.0)
    assert b.unmatched_tracks.tolist() == [0, 1]


def test_recovery_pass_keeps_the_id_of_a_car_that_ran_ahead() -> None:
    """Second pass (association.recovery_gate_m): an established track 4 m behind its car keeps it."""
    from argo_tracker.core.config import TrackerConfig
    from argo_tracker.core.detection import Detections
    from argo_tracker.core.motion import make_kalman_filter
    from argo_tracker.core.tracker import Track, Tracker

    cfg = TrackerConfig()
    cfg.association.recovery_gate_m = 5.0
    tracker = Tracker(cfg, None)
    tracker.tracks = [Track(1, make_kalman_filter(np.zeros(2)), 0.8, 0.0, np.zeros((3, 2)), 0, 10, hits=8)]
    dets = Detections(center_m=np.array([[4.0, 0.0, 0.8]]))
    first = associate(np.zeros((1, 2)), dets.center_m[:, :2], cfg.association.gate_m)
    assert len(first.matches) == 0
    rec = tracker._recover(first, np.zeros((1, 2)), dets)
    assert rec.matches.tolist() == [[0, 0]] and len(rec.unmatched_detections) == 0
    tracker.tracks[0].hits = 2  # a young track does not get the wider gate
    assert len(tracker._recover(first, np.zeros((1, 2)), dets).matches) == 0
