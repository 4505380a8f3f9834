"""Readiness probe for the launcher: a node is ready once the ROS graph shows the topics it
publishes and the services it serves."""

from __future__ import annotations

from rclpy.node import Node

from argo_bringup.core.launcher import NodeSpec


class GraphProbe:
    """Answers ``is_ready(spec)`` from one rclpy node's view of the graph."""

    def __init__(self, node: Node) -> None:
        self.node = node

    def is_ready(self, spec: NodeSpec) -> bool:
        import rclpy

        rclpy.spin_once(self.node, timeout_sec=0.05)
        topics = {name for name, _ in self.node.get_topic_names_and_types()}
        services = {name for name, _ in self.node.get_service_names_and_types()}
        publishing = all(t in topics and self.node.count_publishers(t) > 0 for t in spec.ready_topics)
        return publishing and all(s in services for s in spec.ready_services)
