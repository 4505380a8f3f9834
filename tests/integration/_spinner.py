"""A MultiThreadedExecutor spinning nodes in a background thread for a whole test (nodes that call
services from their own callbacks need more than one thread)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from rclpy.executors import MultiThreadedExecutor

from argo_common.ros.run import stop_executor


class BackgroundSpinner:
    def __init__(self, nodes, num_threads: int = 4) -> None:
        self.executor = MultiThreadedExecutor(num_threads=num_threads)
        for n in nodes:
            self.executor.add_node(n)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    @staticmethod
    def wait(predicate: Callable[[], bool], timeout_s: float = 15.0) -> bool:
        """Poll ``predicate`` until it holds or ``timeout_s`` passes."""
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                return False
            time.sleep(0.02)
        return True

    def stop(self, timeout_s: float = 30.0) -> None:
        """End the loop, let running callbacks finish (a tick may be waiting on a map service
        nobody answers any more: it ends at its timeout), shut the executor down; then the test
        may destroy its nodes."""
        self._stop.set()
        self.thread.join(timeout=timeout_s)
        stop_executor(self.executor, timeout_s)
