"""The loopback-only DDS settings shared by the tests, the demo and ``argo-launch --loopback``:
the Fast DDS profile in ``config/fastdds_loopback.xml``, localhost discovery, and a per-run
domain id. Must be applied before the first ``rclpy.init()`` of a process."""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

LOOPBACK_PROFILE = Path(__file__).resolve().parents[4] / "config" / "fastdds_loopback.xml"


def with_loopback_defaults(env: MutableMapping[str, str]) -> MutableMapping[str, str]:
    """Set (where unset) the loopback profile, localhost discovery and a per-process domain id."""
    env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(LOOPBACK_PROFILE))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", str(101 + os.getpid() % 100))
    return env
