"""``log_player_node``: replays an Argoverse log (AV1 tracking, AV2 sensor, forecasting CSV) as ROS 2 topics.

A thin shell over ``argo_log_player.core``: a reader thread loads and converts frames into a
bounded queue, a publisher thread sends them on schedule (``rate`` × dataset time), and the
executor thread serves ``~/pause``, ``~/resume`` and ``~/step``.
"""

from __future__ import annotations

import gc
import importlib
import sys
import time

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from std_srvs.srv import Trigger

from argo_log_player.conversions import (
    Frames,
    TopicNames,
    clock_msg,
    frame_to_serialized,
    serialize,
    static_tf_msg,
    topic_specs,
)
from argo_log_player.core import LogPlayerError, open_log
from argo_log_player.core.replay import Event, Frame, Replayer, ReplayPlan, select_streams
from argo_log_player.qos import QOS_PROFILES


def msg_class(msgtype: str) -> type:
    """``"sensor_msgs/msg/PointCloud2"`` -> the rclpy message class."""
    pkg, sub, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{sub}"), name)


Item = list[tuple[str, bytes]]


class LogPlayerNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("log_player", **kwargs)

        def param(name: str, default, description: str):
            return self.declare_parameter(name, default, ParameterDescriptor(description=description)).value

        def number(name: str, default: float, description: str) -> float:
            # dynamic typing: `-p rate:=0` (an integer on the command line) must work like 0.0
            value = self.declare_parameter(
                name, default, ParameterDescriptor(description=description, dynamic_typing=True)
            ).value
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise LogPlayerError(f"parameter {name} must be a number, got {value!r}")
            return float(value)

        log_dir = str(
            param("log_dir", "", "AV1 tracking log dir, AV2 sensor log dir or forecasting CSV (required)")
        )
        fmt = str(param("format", "auto", "auto | av1 | av2 | forecasting_csv"))
        rate = number("rate", 1.0, "speed factor vs dataset time; 0 = as fast as possible")
        loop = bool(param("loop", False, "restart at the beginning after the end (time jumps back)"))
        start_offset_s = number("start_offset_s", 0.0, "skip this many seconds from the log start")
        duration_s = number("duration_s", 0.0, "replay at most this many seconds (0 = to the end)")
        sensors = list(
            param(
                "sensors",
                ["all"],
                "streams: all, lidar, cameras, ring_cameras, stereo_cameras, <camera name>, poses, labels",
            )
        )
        self.publish_clock = bool(param("publish_clock", True, "publish dataset time on /clock"))
        prefix = str(param("topic_prefix", "/argo", "prefix of the sensor and ground-truth topics"))
        map_frame = str(param("map_frame", "map", "frame of poses and ground truth (the city frame)"))
        base_frame = str(param("base_frame", "base_link", "egovehicle frame"))
        queue_size = int(param("queue_size", 64, "read-ahead queue length (frames)"))
        start_paused = bool(
            param("start_paused", False, "wait for ~/resume or ~/step before the first frame")
        )
        self.resume_match_timeout_s = number(
            "resume_match_timeout_s",
            3.0,
            "~/resume first waits up to this long until every subscriber the ROS graph shows on our "
            "topics is matched to our publisher (one discovered but not yet matched would miss frames)",
        )
        priority = int(
            param(
                "realtime_priority",
                0,
                "SCHED_FIFO priority of the publisher thread (Linux, needs CAP_SYS_NICE); 0 = normal scheduling",
            )
        )

        if not log_dir:
            raise LogPlayerError("parameter log_dir is required (-p log_dir:=/path/to/log)")
        self.log = open_log(log_dir, fmt)
        for w in self.log.warnings:
            self.get_logger().warning(w)
        selection, sel_warnings = select_streams(self.log, sensors)
        for w in sel_warnings:
            self.get_logger().warning(w)
        self.plan = ReplayPlan.build(self.log, selection, start_offset_s, duration_s)
        self.names = TopicNames(prefix)
        self.frames = Frames(map_frame, base_frame)
        self.pubs = {
            s.topic: self.create_publisher(msg_class(s.msgtype), s.topic, QOS_PROFILES[s.qos])
            for s in topic_specs(self.log, selection, self.names, self.publish_clock)
        }
        if self.names.tf_static in self.pubs:
            self.pubs[self.names.tf_static].publish(
                serialize(static_tf_msg(self.log.calibration, self.plan.start_ns, self.frames))
            )
        self._last_clock_ns: int | None = None
        self.sent_messages = 0
        self.sent_bytes = 0

        self.create_service(Trigger, "~/pause", self._on_pause)
        self.create_service(Trigger, "~/resume", self._on_resume)
        self.create_service(Trigger, "~/step", self._on_step)

        self.replayer: Replayer[Item] = Replayer(
            self.log,
            self.plan,
            self._prepare,
            self._publish,
            rate=rate,
            loop=loop,
            queue_size=queue_size,
            start_paused=start_paused,
            on_loop=self._on_loop,
            on_warning=lambda text: self.get_logger().warning(text),
            on_done=self._on_done,
            item_size=lambda item: sum(len(b) for _, b in item),
            publisher_priority=priority,
        )
        self.get_logger().info(
            f"{self.log.summary()}; replaying {len(self.plan)} events "
            f"({(self.plan.end_ns - self.plan.start_ns) * 1e-9:.2f} s) of {selection.describe()} at rate {rate}"
            + (" (looping)" if loop else "")
        )
        self.replayer.start()

    # -- replay callbacks (reader / publisher threads) -------------------------------------
    def _prepare(self, frame: Frame) -> Item:
        return frame_to_serialized(frame, self.log, self.names, self.frames)

    def _publish(self, event: Event, item: Item) -> None:
        if not self.context.ok():  # shutting down (Ctrl-C): end the replay quietly
            self.replayer.request_stop()
            return
        if self.publish_clock and event.timestamp_ns != self._last_clock_ns:
            self.pubs[self.names.clock].publish(serialize(clock_msg(event.timestamp_ns)))
            self._last_clock_ns = event.timestamp_ns
            self.sent_messages += 1
        for topic, data in item:
            self.pubs[topic].publish(data)
            self.sent_messages += 1
            self.sent_bytes += len(data)

    def _on_loop(self, pass_index: int) -> None:
        self.get_logger().info(
            f"loop {pass_index}: dataset time jumps back to {self.plan.start_ns}", throttle_duration_sec=10.0
        )
        if self.publish_clock:
            self.pubs[self.names.clock].publish(serialize(clock_msg(self.plan.start_ns)))
            self._last_clock_ns = self.plan.start_ns
            self.sent_messages += 1

    def _on_done(self) -> None:
        s = self.replayer.stats
        timing = ""
        if self.replayer.rate > 0:
            p50, p99, worst = s.send_error_percentiles_ms()
            timing = f"; send error p50 {p50:.2f} ms, p99 {p99:.2f} ms, max {worst:.2f} ms"
        self.get_logger().info(
            f"replay finished: {s.published} events ({s.by_kind}), {s.skipped} skipped, "
            f"{self.sent_messages} messages ({self.sent_bytes / 1e6:.1f} MB), "
            f"{s.dataset_s:.2f} s of data in {s.wall_s:.2f} s" + timing
        )

    # -- services ----------------------------------------------------------------------------
    def _on_pause(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        self.replayer.pause()
        resp.success, resp.message = True, f"paused at {self.replayer.current_ns}"
        return resp

    def _on_resume(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        unmatched = self._wait_subscribers_matched(self.resume_match_timeout_s)
        self.replayer.resume()
        resp.success, resp.message = True, "resumed"
        if unmatched:
            resp.message += (
                f" (not matched after {self.resume_match_timeout_s:.1f} s: {', '.join(unmatched)})"
            )
            self.get_logger().warning(f"resumed with subscribers not matched yet on {', '.join(unmatched)}")
        return resp

    def _wait_subscribers_matched(self, timeout_s: float) -> list[str]:
        """Wait until each publisher has matched every subscriber the graph knows of on its
        topic (discovery is not symmetric: a subscriber seen by others may not be matched to us
        yet); returns the topics still short at the deadline (e.g. a subscriber with an
        incompatible QoS never matches)."""
        deadline = time.monotonic() + timeout_s
        while True:
            short = [
                t for t, p in self.pubs.items() if p.get_subscription_count() < self.count_subscribers(t)
            ]
            if not short or time.monotonic() >= deadline:
                return short
            time.sleep(0.02)

    def _on_step(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        event = self.replayer.step()
        if event is None:
            resp.success, resp.message = False, "no further frame to step to (end of log)"
        else:
            resp.success, resp.message = True, f"stepped to {event.kind_name} at {event.timestamp_ns}"
        return resp

    def destroy_node(self) -> None:
        self.replayer.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    # A shorter GIL switch interval lets the publisher thread wake on time while the reader decodes.
    sys.setswitchinterval(0.001)
    rclpy.init(args=args)
    try:
        node = LogPlayerNode()
    except (LogPlayerError, ParameterException) as exc:
        print(f"log_player_node: error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(2)
    gc.freeze()  # long-lived objects out of the collector's way: shorter GC pauses on the publish path
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
