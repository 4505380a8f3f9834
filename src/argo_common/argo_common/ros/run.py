"""The ``main()`` every node console script shares: init, spin until Ctrl-C or an external
shutdown, destroy the node, shut rclpy down (Jazzy raises ExternalShutdownException from spin)."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor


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
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
