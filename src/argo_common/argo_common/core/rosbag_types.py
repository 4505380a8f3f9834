"""A rosbags typestore that knows ROS 2 Jazzy's types plus argo_msgs (for bag writing/reading).

rosbags is ROS-free: it needs the .msg definitions of our own package, which are found in the
ament index (``share/argo_msgs/msg``, installed by ``make setup`` or colcon) or in the source tree.
"""

from __future__ import annotations

import os
import sys
from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

_SRC_MSGS = Path(__file__).resolve().parents[3] / "argo_msgs" / "msg"


def argo_msgs_dir() -> Path:
    """The directory holding argo_msgs' .msg files."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in [*prefixes, sys.prefix]:
        candidate = Path(prefix) / "share" / "argo_msgs" / "msg"
        if candidate.is_dir():
            return candidate
    if _SRC_MSGS.is_dir():
        return _SRC_MSGS
    raise FileNotFoundError("argo_msgs .msg files not found (run `make setup` or source a colcon install)")


@lru_cache(maxsize=1)
def argo_typestore() -> Typestore:
    """Jazzy's standard types + every argo_msgs message."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for msg_file in sorted(argo_msgs_dir().glob("*.msg")):
        types.update(get_types_from_msg(msg_file.read_text(), f"argo_msgs/msg/{msg_file.stem}"))
    store.register(types)
    return store
