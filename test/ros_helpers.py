"""Helpers for integration tests: an in-process rclpy client node and bounded waits."""
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor


class Client:
    """A test-side node: subscribe, publish and call services with a timeout on every wait."""

    def __init__(self, name: str = 'test_client'):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received = {}

    def subscribe(self, msg_type, topic: str, qos=10):
        self.received[topic] = []
        self.node.create_subscription(msg_type, topic, self.received[topic].append, qos)
        return self.received[topic]

    def spin_until(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return bool(predicate())

    def call(self, srv_type, name: str, request, timeout: float = 20.0):
        client = self.node.create_client(srv_type, name)
        try:
            assert self.spin_until(client.service_is_ready, timeout), f'service {name} not available'
            future = client.call_async(request)
            assert self.spin_until(future.done, timeout), f'no answer from {name} within {timeout} s'
            return future.result()
        finally:
            self.node.destroy_client(client)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
