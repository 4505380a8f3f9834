"""End to end: argo-demo runs log player, map server, tracker, forecaster and the recorder as
separate processes over loopback DDS on a short synthesized log."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.e2e, pytest.mark.ros]

BIN = Path(sys.executable).parent


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("demo")
    env = dict(os.environ)
    # The procedural town: the same scene with or without Argoverse data on the machine.
    env["ARGOVERSE_DATA"] = str(out / "no_data")
    (out / "no_data").mkdir()
    proc = subprocess.run(
        [str(BIN / "argo-demo"), "--out", str(out), "--sweeps", "60", "--rate", "0.5", "--method", "const_vel",
         "--drain-s", "3"],
        env=env, capture_output=True, text=True, timeout=400,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "PROCEDURAL" in proc.stdout
    return out


def test_outputs_exist(demo_run: Path) -> None:
    assert (demo_run / "bev.png").stat().st_size > 10_000
    assert list((demo_run / "bag").glob("*.mcap"))
    metrics = json.loads((demo_run / "metrics.json").read_text())
    assert metrics["exit_codes"] and all(code == 0 for code in metrics["exit_codes"].values())
    for topic in (
        "/argo/lidar/points",
        "/tf",
        "/argo/map/lanes",
        "/argo/tracker/objects",
        "/argo/forecaster/forecasts",
    ):
        assert metrics["topics"].get(topic, 0) > 0, topic
    assert (
        metrics["topics"]["/argo/lidar/points"] == 60
    )  # every sweep recorded (replay started after subscribers)


def test_tracks_match_ground_truth(demo_run: Path) -> None:
    tracking = json.loads((demo_run / "metrics.json").read_text())["tracking"]
    assert tracking["n_sweeps"] >= 30, "tracker fell far behind the replay"
    within_100 = tracking["ranges"]["100"]
    assert within_100["GT"] >= 50  # vehicles with LiDAR returns, summed over the scored sweeps
    assert within_100["MOTA"] >= 50.0
    assert within_100["MOTP_D"] < 1.0


def test_forecasts_arrive_and_are_scored(demo_run: Path) -> None:
    from rosbags.rosbag2 import Reader

    from argo_common.core.rosbag_types import argo_typestore

    metrics = json.loads((demo_run / "metrics.json").read_text())
    assert metrics["forecasting"]["n_forecasts_scored"] > 0
    assert np.isfinite(metrics["forecasting"]["minFDE"])
    store = argo_typestore()
    with Reader(demo_run / "bag") as reader:
        conns = [c for c in reader.connections if c.topic == "/argo/forecaster/forecasts"]
        n = 0
        for conn, _t, raw in reader.messages(connections=conns):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            for f in msg.forecasts:
                assert 1 <= len(f.trajectories) <= 6
                assert all(len(t.path) == 30 for t in f.trajectories)
                assert sum(t.probability for t in f.trajectories) == pytest.approx(1.0, abs=1e-3)
                n += 1
        assert n > 0


def test_latency_measured(demo_run: Path) -> None:
    lat = json.loads((demo_run / "metrics.json").read_text())["latency_ms"]
    assert lat["n"] > 0
    assert 0.0 < lat["p50"] <= lat["p99"] < 5000.0
