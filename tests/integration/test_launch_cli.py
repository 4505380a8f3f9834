"""argo-launch as a user runs it: nodes come up as processes, Ctrl-C stops them all cleanly."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros


def test_ctrl_c_stops_the_pipeline_cleanly(tmp_path: Path, ros_node, spin) -> None:
    synth = pytest.importorskip("argo_synth.core.procedural")
    synth.procedural_scenario(seed=3, num_sweeps=2, map_dir=tmp_path / "map")
    cmd = [str(Path(sys.executable).parent / "argo-launch"), "--log-dir", str(tmp_path), "--map", str(tmp_path / "map"),
           "--nodes", "map_server", "--loopback"]  # fmt: skip
    proc = subprocess.Popen(
        cmd, env=os.environ.copy(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    try:
        assert spin(ros_node, lambda: ros_node.count_publishers("/argo/map/lanes") > 0, timeout_s=60.0)
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out[-2000:]
    assert "starting map_server" in out and "Ctrl-C: stopping" in out
    # the map server process is gone with the launcher
    assert spin(ros_node, lambda: ros_node.count_publishers("/argo/map/lanes") == 0, timeout_s=10.0)


def test_bad_set_argument_is_a_one_line_error() -> None:
    proc = subprocess.run(
        [str(Path(sys.executable).parent / "argo-launch"), "--log-dir", "x", "--map", "y", "--set", "nonsense"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode != 0 and "NODE.PARAM=VALUE" in proc.stderr + proc.stdout
