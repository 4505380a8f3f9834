"""A process launcher for machines without ``ros2 launch``, with the same semantics as our launch
files: each node is a separate process started with its package's parameter YAML (the one source
of parameters) plus overrides; the launcher waits for each node to be ready, forwards Ctrl-C,
fails the run when a required node fails, and leaves no orphans (children get SIGTERM through
PR_SET_PDEATHSIG if the launcher itself dies).
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

PR_SET_PDEATHSIG = 1


class LaunchError(RuntimeError):
    """A node failed to start, did not become ready, or exited with an error."""


def _format_param(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ",".join(_format_param(v) for v in value) + "]"
    if isinstance(value, str):
        return value if value else "''"
    return repr(value)


@dataclass
class NodeSpec:
    """One node process: its console script, parameter file(s) and overrides."""

    name: str
    executable: str
    params_files: list[Path] = field(default_factory=list)
    parameters: dict[str, Any] = field(default_factory=dict)
    ready_topics: list[str] = field(default_factory=list)  # published topics that mean "ready"
    ready_services: list[str] = field(default_factory=list)
    required: bool = True
    exit_ends_run: bool = False  # a clean exit of this node (e.g. replay finished) ends the run
    extra_args: list[str] = field(default_factory=list)

    def command(self) -> list[str]:
        exe = self.executable
        venv_exe = Path(sys.executable).parent / exe
        if venv_exe.exists():
            exe = str(venv_exe)
        cmd = [exe, *self.extra_args, "--ros-args", "-r", f"__node:={self.name}"]
        for f in self.params_files:
            cmd += ["--params-file", str(f)]
        for key, value in self.parameters.items():
            cmd += ["-p", f"{key}:={_format_param(value)}"]
        return cmd


def _set_pdeathsig() -> None:  # runs in the child between fork and exec
    # the Ctrl-C we forward must reach the node even when this launcher was started with SIGINT
    # ignored (a background job of a non-interactive shell, nohup): an ignored disposition is
    # inherited across exec, and Python then installs no KeyboardInterrupt handler at all
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


@dataclass
class _Running:
    spec: NodeSpec
    proc: subprocess.Popen
    log_path: Path | None
    pump: threading.Thread | None


class ProcessLauncher:
    """Start, watch and stop a set of node processes."""

    def __init__(
        self,
        log_dir: Path | None = None,
        env: Mapping[str, str] | None = None,
        echo: Callable[[str], None] | None = None,
    ) -> None:
        self.log_dir = log_dir
        self.env = dict(os.environ if env is None else env)
        self.echo = echo
        self.running: list[_Running] = []
        self.return_codes: dict[str, int] = {}
        self._stopping = False

    # -- starting ------------------------------------------------------------------------------
    def start(self, spec: NodeSpec) -> subprocess.Popen:
        log_file: IO[str] | None = None
        log_path = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            log_path = self.log_dir / f"{spec.name}.log"
            log_file = log_path.open("w", buffering=1)
        proc = subprocess.Popen(
            spec.command(),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=self.env,
            text=True,
            preexec_fn=_set_pdeathsig,
        )
        pump = threading.Thread(target=self._pump, args=(spec.name, proc, log_file), daemon=True)
        pump.start()
        self.running.append(_Running(spec, proc, log_path, pump))
        return proc

    def _pump(self, name: str, proc: subprocess.Popen, log_file: IO[str] | None) -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            if log_file is not None:
                log_file.write(line)
            if self.echo is not None:
                self.echo(f"[{name}] {line.rstrip()}")
        if log_file is not None:
            log_file.close()

    def wait_ready(self, spec: NodeSpec, is_ready: Callable[[NodeSpec], bool], timeout_s: float) -> None:
        """Poll ``is_ready(spec)`` until true; raise if the process dies or the deadline passes."""
        proc = self._proc(spec.name)
        deadline = time.monotonic() + timeout_s
        while not is_ready(spec):
            if proc.poll() is not None:
                raise LaunchError(
                    f"{spec.name} exited with code {proc.returncode} before it was ready{self._tail(spec.name)}"
                )
            if time.monotonic() > deadline:
                raise LaunchError(f"{spec.name} not ready after {timeout_s:.0f} s{self._tail(spec.name)}")
            time.sleep(0.1)

    # -- watching ------------------------------------------------------------------------------
    def check(self) -> str | None:
        """Name of a node whose exit ends the run (clean exit of an ``exit_ends_run`` node), or
        None while all run. Raises LaunchError when a required node failed."""
        for r in self.running:
            rc = r.proc.poll()
            if rc is None:
                continue
            self.return_codes.setdefault(r.spec.name, rc)
            if rc != 0 and r.spec.required:
                raise LaunchError(f"{r.spec.name} exited with code {rc}{self._tail(r.spec.name)}")
            if rc == 0 and r.spec.exit_ends_run:
                return r.spec.name
        return None

    def spin(
        self, until: Callable[[], bool] | None = None, timeout_s: float | None = None, poll_s: float = 0.2
    ) -> str:
        """Block until a node ends the run, ``until()`` holds, or the timeout; returns why."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            ended = self.check()
            if ended is not None:
                return f"{ended} finished"
            if until is not None and until():
                return "condition met"
            if deadline is not None and time.monotonic() > deadline:
                return "timeout"
            time.sleep(poll_s)

    # -- stopping ------------------------------------------------------------------------------
    def shutdown(self, timeout_s: float = 10.0, order: Iterable[str] | None = None) -> dict[str, int]:
        """SIGINT every node (in ``order`` first, else reverse start order), then SIGTERM/SIGKILL
        stragglers; returns each node's exit code."""
        self._stopping = True
        started = [r.spec.name for r in reversed(self.running)]
        names = [n for n in (order or []) if n in started]  # ``order`` may name nodes never started
        names += [n for n in started if n not in names]
        for name in names:
            r = self._find(name)
            if r.proc.poll() is None:
                r.proc.send_signal(signal.SIGINT)
                try:
                    r.proc.wait(timeout=timeout_s)
                except subprocess.TimeoutExpired:
                    r.proc.terminate()
                    try:
                        r.proc.wait(timeout=3.0)
                    except subprocess.TimeoutExpired:
                        r.proc.kill()
                        r.proc.wait()
            self.return_codes.setdefault(name, r.proc.returncode)
        for r in self.running:
            if r.pump is not None:
                r.pump.join(timeout=2.0)
        return dict(self.return_codes)

    def failed(self) -> dict[str, int]:
        """Nodes whose exit code was neither 0 nor the result of our own SIGINT."""
        ok = {0, -signal.SIGINT, 128 + signal.SIGINT}
        return {n: rc for n, rc in self.return_codes.items() if rc not in ok}

    # -- helpers -------------------------------------------------------------------------------
    def _find(self, name: str) -> _Running:
        for r in self.running:
            if r.spec.name == name:
                return r
        raise KeyError(name)

    def _proc(self, name: str) -> subprocess.Popen:
        return self._find(name).proc

    def _tail(self, name: str, lines: int = 15) -> str:
        r = self._find(name)
        if r.log_path is None or not r.log_path.exists():
            return ""
        text = r.log_path.read_text(errors="replace").splitlines()[-lines:]
        return "\n  " + "\n  ".join(text) if text else ""
