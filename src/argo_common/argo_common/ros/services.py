"""Service calls from a node that another thread spins (the nodes' worker callbacks)."""

from __future__ import annotations

import threading
from typing import Any


def call_with_timeout(client: Any, request: Any, timeout_s: float) -> Any | None:
    """Send ``request`` on ``client`` and wait up to ``timeout_s`` for the answer, without
    spinning (the node's executor does, on another thread). ``None`` when no answer came in time;
    the pending request is then dropped, so a late answer is ignored and nothing accumulates."""
    done = threading.Event()
    future = client.call_async(request)
    future.add_done_callback(lambda _f: done.set())
    if not done.wait(timeout_s):
        client.remove_pending_request(future)
        return None
    return future.result()
