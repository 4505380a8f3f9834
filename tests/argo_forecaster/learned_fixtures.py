"""Synthetic scenes for the learned-method tests: lane-following agents on a small fake map."""

from __future__ import annotations

from typing import Any

import numpy as np

from argo_forecaster.core.types import OBS_LEN, PRED_LEN, SEQ_LEN, ObservedScene, Sequence, Track

DT = 0.1


def straight_lane() -> np.ndarray:
    x = np.linspace(-100.0, 200.0, 61)
    return np.stack([x, np.zeros_like(x)], axis=1)


def left_turn_lane(radius_m: float = 20.0) -> np.ndarray:
    """Straight along +x until x = 0, then a quarter circle to the left, then straight along +y."""
    before = np.stack([np.linspace(-100.0, 0.0, 21), np.zeros(21)], axis=1)
    th = np.linspace(0.0, np.pi / 2, 19)[1:]
    arc = np.stack([radius_m * np.sin(th), radius_m * (1 - np.cos(th))], axis=1)
    after = np.stack([np.full(20, radius_m), radius_m + np.linspace(5.0, 100.0, 20)], axis=1)
    return np.concatenate([before, arc, after])


class FakeMap:
    """Two candidate centerlines everywhere: straight on, or turn left at x = 0."""

    def __init__(self) -> None:
        self.lines = [straight_lane(), left_turn_lane()]
        self.calls = 0

    def get_candidate_centerlines_for_traj(
        self, traj_xy: np.ndarray, max_candidates: int = 6, *, city_name: str | None = None, **_: Any
    ) -> list[np.ndarray]:
        self.calls += 1
        return [cl.copy() for cl in self.lines[:max_candidates]]


def _along(line: np.ndarray, s: np.ndarray) -> np.ndarray:
    from argo_forecaster.core.learned.geometry import arc_lengths

    cum = arc_lengths(line)
    return np.stack([np.interp(s, cum, line[:, 0]), np.interp(s, cum, line[:, 1])], axis=1)


def lane_sequence(seq_id: str, speed_mps: float, turn: bool, start_x: float = -30.0, noise_m: float = 0.0,
                  rng: np.random.Generator | None = None) -> Sequence:  # fmt: skip
    """An agent following the straight or the left-turn lane at a constant speed (10 Hz)."""
    line = left_turn_lane() if turn else straight_lane()
    s0 = start_x + 100.0  # both lines start at x = -100 (start_x: arc length relative to x = 0)
    t = DT * np.arange(SEQ_LEN)
    xy = _along(line, s0 + speed_mps * t)
    if noise_m and rng is not None:
        xy = xy + rng.normal(0.0, noise_m, xy.shape)
    ts = 100.0 + t
    other = Track("other", "OTHERS", ts[:OBS_LEN], xy[:OBS_LEN] + np.array([0.0, 3.5]))
    scene = ObservedScene(
        seq_id=seq_id,
        city_name="PIT",
        agent=Track("agent", "AGENT", ts[:OBS_LEN], xy[:OBS_LEN]),
        others=[other],
        future_timestamps_s=ts[OBS_LEN:],
    )
    return Sequence(scene=scene, gt_future_xy=xy[OBS_LEN:].copy())


def lane_dataset(n: int, seed: int = 0) -> list[Sequence]:
    """``n`` sequences at 4-14 m/s: half straight on, half turning left (already 3-10 m into
    the turn at the last observation, so the history tells which)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        speed = float(rng.uniform(4.0, 14.0))
        turn = bool(i % 2)
        obs_end_s = float(rng.uniform(3.0, 10.0) if turn else rng.uniform(-40.0, 40.0))  # arc length past x=0
        start = obs_end_s - speed * DT * (OBS_LEN - 1)
        out.append(lane_sequence(f"s{i}", speed, turn, start, noise_m=0.05, rng=rng))
    return out


def write_csv(
    path: Any, seq_tracks: dict[str, tuple[str, np.ndarray, np.ndarray]], city: str = "PIT"
) -> None:
    """Write an AV1 forecasting CSV: {track_id: (object_type, timestamps (T,), xy (T, 2))}."""
    rows = []
    for tid, (otype, ts, xy) in seq_tracks.items():
        for t, (x, y) in zip(ts, xy):
            rows.append((float(t), tid, otype, float(x), float(y)))
    rows.sort(key=lambda r: (r[0], r[1]))
    with open(path, "w") as f:
        f.write("TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME\n")
        for t, tid, otype, x, y in rows:
            f.write(f"{t:.6f},{tid},{otype},{x:.4f},{y:.4f},{city}\n")


__all__ = [
    "PRED_LEN",
    "FakeMap",
    "lane_dataset",
    "lane_sequence",
    "left_turn_lane",
    "straight_lane",
    "write_csv",
]
