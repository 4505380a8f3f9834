"""The ``main()`` every node console script shares: init, spin until Ctrl-C or an external
shutdown, destroy the node, shut rclpy down (Jazzy raises ExternalShutdownException from spin)."""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, MultiThreadedExecutor


def stop_executor(
    executor: Executor, spin_thread: threading.Thread | None = None, timeout_s: float = 10.0
) -> bool:
    """Shut ``executor`` down and wait (up to ``timeout_s``) for the callbacks it already started;
    call it before destroying the executor's nodes. Returns whether everything finished in time.

    Jazzy's ``Executor.shutdown`` returns without waiting for running callbacks, and a
    ``MultiThreadedExecutor`` may still hold callbacks queued in its thread pool: one that runs
    after its node is destroyed fails with ``InvalidHandle``, printed at interpreter exit as "The
    following exception was never retrieved". Here the spinning thread (if any) is joined, queued
    callbacks are cancelled and running ones are waited for.
    """
    executor.shutdown(timeout_sec=0)
    if spin_thread is not None:
        spin_thread.join(timeout=timeout_s)
    pool = getattr(executor, "_executor", None)  # the MultiThreadedExecutor's worker pool
    if not isinstance(pool, ThreadPoolExecutor):
        return spin_thread is None or not spin_thread.is_alive()
    drain = threading.Thread(target=pool.shutdown, kwargs={"wait": True, "cancel_futures": True}, daemon=True)
    drain.start()
    drain.join(timeout=timeout_s)
    return not drain.is_alive() and (spin_thread is None or not spin_thread.is_alive())


def run_node(
    make_node: Callable[[], Any],
    args: list[str] | None = None,
    *,
    threads: int = 1,
    fatal: tuple[type[BaseException], ...] = (),
    name: str = "",
) -> None:
    """Spin ``make_node()`` (in a MultiThreadedExecutor of ``threads`` when > 1).

    An exception of a ``fatal`` type (raised while building or spinning) is printed as
    ``name: message`` and exits with status 1. A node with a ``close()`` method (the recorder) has it
    called before it is destroyed, so nothing it wrote is lost.
    """
    rclpy.init(args=args)
    node = None
    executor: Executor | None = None
    try:
        node = make_node()
        if threads > 1:
            executor = MultiThreadedExecutor(num_threads=threads)
            executor.add_node(node)
            executor.spin()
        else:
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except fatal as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        raise SystemExit(1) from exc
    finally:
        if executor is not None:
            stop_executor(executor)
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
