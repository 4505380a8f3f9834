"""Peer process for the middleware tests: publishes a big PointCloud2 and serves GetGroundHeight.

Run as ``python _middleware_peer.py SEED N_POINTS``; prints READY once its endpoints exist and
exits on SIGINT/SIGTERM or after 60 s.
"""

from __future__ import annotations

import signal
import sys
import time

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Header

from argo_common.ros.conversions import array_to_pointcloud2
from argo_msgs.srv import GetGroundHeight


def make_cloud(seed: int, n: int) -> np.ndarray:
    """The deterministic cloud both processes can build: x y z intensity float32 + ring uint16."""
    rng = np.random.default_rng(seed)
    dtype = np.dtype(
        [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4"), ("laser_number", "<u2")]
    )
    cloud = np.empty(n, dtype=dtype)
    for name in ("x", "y", "z"):
        cloud[name] = rng.uniform(-100, 100, n)
    cloud["intensity"] = rng.uniform(0, 255, n)
    cloud["laser_number"] = rng.integers(0, 64, n)
    return cloud


CLOUD_QOS = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


class Peer(Node):
    def __init__(self, seed: int, n: int) -> None:
        super().__init__("middleware_peer")
        self.pub = self.create_publisher(PointCloud2, "/test/middleware/cloud", CLOUD_QOS)
        header = Header(frame_id="base_link")
        header.stamp.sec = seed
        self.pub.publish(array_to_pointcloud2(make_cloud(seed, n), header))
        self.srv = self.create_service(GetGroundHeight, "/test/middleware/ground_height", self.on_height)

    def on_height(self, req: GetGroundHeight.Request, resp: GetGroundHeight.Response):
        x = np.asarray(req.x, dtype=np.float64)
        y = np.asarray(req.y, dtype=np.float64)
        if x.shape != y.shape:
            resp.success, resp.message = False, f"x has {x.size} values, y has {y.size}"
            return resp
        h = x + 2.0 * y
        valid = np.isfinite(h)
        resp.height = np.where(valid, h, np.nan).tolist()
        resp.valid = valid.tolist()
        resp.success, resp.message = True, f"{int(valid.sum())}/{valid.size} valid"
        return resp


def main() -> None:
    seed, n = int(sys.argv[1]), int(sys.argv[2])
    rclpy.init()
    node = Peer(seed, n)
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    print("READY", flush=True)
    deadline = time.monotonic() + 60.0
    try:
        while rclpy.ok() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
