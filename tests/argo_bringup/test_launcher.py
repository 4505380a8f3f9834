"""The ROS-less process launcher: Ctrl-C forwarded, failures fail the run, readiness, no orphans."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from argo_bringup.core.launcher import LaunchError, NodeSpec, ProcessLauncher

FAKE_NODE = textwrap.dedent(
    """
    import signal, sys, time, pathlib
    args = sys.argv[1:]
    mode = args[0]
    print("args", " ".join(args), flush=True)
    if mode == "fail":
        time.sleep(0.3); sys.exit(3)
    if mode == "done":
        time.sleep(0.3); sys.exit(0)
    pathlib.Path(args[1]).write_text("ready")
    try:
        while True:
            time.sleep(0.05)
    except KeyboardInterrupt:
        print("interrupted cleanly", flush=True)
        sys.exit(0)
    """
)


@pytest.fixture
def fake(tmp_path: Path) -> Path:
    script = tmp_path / "fake_node.py"
    script.write_text(FAKE_NODE)
    return script


def spec(fake: Path, name: str, mode: str, marker: Path | None = None, **kw) -> NodeSpec:
    return NodeSpec(
        name=name,
        executable=sys.executable,
        extra_args=[str(fake), mode, str(marker or "")],
        parameters={"rate": 0.5, "loop": True, "sensors": ["lidar", "poses"], "log_dir": "/x y"},
        **kw,
    )


def test_command_line_carries_params(fake: Path, tmp_path: Path) -> None:
    cmd = spec(fake, "player", "run").command()
    assert cmd[cmd.index("--ros-args") :] == [
        "--ros-args", "-r", "__node:=player",
        "-p", "rate:=0.5", "-p", "loop:=true", "-p", "sensors:=[lidar,poses]", "-p", "log_dir:=/x y",
    ]  # fmt: skip


def test_sigint_forwarded_and_clean_exit(fake: Path, tmp_path: Path) -> None:
    launcher = ProcessLauncher(log_dir=tmp_path / "logs")
    marker = tmp_path / "ready"
    s = spec(fake, "runner", "run", marker)
    launcher.start(s)
    launcher.wait_ready(s, lambda _s: marker.exists(), timeout_s=10)
    assert launcher.spin(timeout_s=0.5) == "timeout"
    codes = launcher.shutdown(timeout_s=10, order=["never_started", "runner"])
    assert codes == {"runner": 0}
    assert launcher.failed() == {}
    assert "interrupted cleanly" in (tmp_path / "logs" / "runner.log").read_text()


def test_failing_required_node_fails_the_run(fake: Path, tmp_path: Path) -> None:
    launcher = ProcessLauncher(log_dir=tmp_path / "logs")
    launcher.start(spec(fake, "bad", "fail"))
    launcher.start(spec(fake, "good", "run", tmp_path / "m"))
    with pytest.raises(LaunchError, match="bad exited with code 3"):
        launcher.spin(timeout_s=10)
    codes = launcher.shutdown(timeout_s=10)
    assert codes["bad"] == 3 and codes["good"] == 0
    assert launcher.failed() == {"bad": 3}


def test_clean_exit_of_a_finishing_node_ends_the_run(fake: Path, tmp_path: Path) -> None:
    launcher = ProcessLauncher()
    launcher.start(spec(fake, "player", "done", exit_ends_run=True))
    launcher.start(spec(fake, "other", "run", tmp_path / "m2"))
    assert launcher.spin(timeout_s=10) == "player finished"
    assert launcher.shutdown(timeout_s=10) == {"player": 0, "other": 0}


def test_not_ready_raises_with_log_tail(fake: Path, tmp_path: Path) -> None:
    launcher = ProcessLauncher(log_dir=tmp_path / "logs")
    s = spec(fake, "slow", "run", tmp_path / "never")
    launcher.start(s)
    with pytest.raises(LaunchError, match="slow not ready"):
        launcher.wait_ready(s, lambda _s: False, timeout_s=1.0)
    launcher.shutdown(timeout_s=5)


def test_children_die_with_the_launcher(fake: Path, tmp_path: Path) -> None:
    """No orphans: killing the launcher process (even with SIGKILL) takes its nodes down."""
    pidfile = tmp_path / "child.pid"
    marker = tmp_path / "ready"
    driver = tmp_path / "driver.py"
    driver.write_text(
        textwrap.dedent(
            f"""
            import sys, time, pathlib
            sys.path.insert(0, {str(Path(__file__).resolve().parents[2] / "src" / "argo_bringup")!r})
            from argo_bringup.core.launcher import NodeSpec, ProcessLauncher
            launcher = ProcessLauncher()
            proc = launcher.start(NodeSpec(name="child", executable=sys.executable,
                                           extra_args=[{str(fake)!r}, "run", {str(marker)!r}]))
            pathlib.Path({str(pidfile)!r}).write_text(str(proc.pid))
            time.sleep(60)
            """
        )
    )
    drv = subprocess.Popen([sys.executable, str(driver)])
    deadline = time.monotonic() + 15
    while not (pidfile.exists() and marker.exists()) and time.monotonic() < deadline:
        time.sleep(0.05)
    child = int(pidfile.read_text())
    drv.send_signal(signal.SIGKILL)
    drv.wait()
    deadline = time.monotonic() + 10
    alive = True
    while alive and time.monotonic() < deadline:
        try:
            os.kill(child, 0)
            with open(f"/proc/{child}/stat") as f:
                alive = f.read().split()[2] != "Z"
        except (ProcessLookupError, FileNotFoundError):
            alive = False
        time.sleep(0.05)
    assert not alive, "child outlived its launcher"
