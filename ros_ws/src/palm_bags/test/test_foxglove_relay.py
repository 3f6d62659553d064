"""foxglove_relay over real DDS and a real WebSocket: a client speaking `foxglove.sdk.v1` sees
every topic advertised with its ros2msg schema, subscribes, and decodes the CDR it receives with
rclpy's deserializer; latched topics reach a late second client; nothing is subscribed over DDS
for a channel no client watches."""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
import time
from pathlib import Path

import pytest
import rclpy
from geometry_msgs.msg import TransformStamped
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from palm_bags.foxglove_relay import package_asset
from palm_common.process import NodeProcess, isolated_environment, wait_until

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class FoxgloveClient:
    """The smallest WebSocket client (RFC 6455) that speaks the Foxglove protocol's JSON and
    message-data frames: enough to test the relay without another dependency."""

    def __init__(self, port: int) -> None:
        self.sock = _connect(port, 30.0)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                "Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n"
            ).encode()
        )
        self.buffer = b""
        while b"\r\n\r\n" not in self.buffer:
            self.buffer += self.sock.recv(4096)
        head, self.buffer = self.buffer.split(b"\r\n\r\n", 1)
        assert b" 101 " in head.split(b"\r\n")[0] and b"foxglove.sdk.v1" in head, head
        self.channels: dict[str, dict] = {}  # by topic
        self.received: dict[int, list[bytes]] = {}  # by subscription id

    def _read(self, n: int) -> bytes:
        while len(self.buffer) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("server closed")
            self.buffer += chunk
        out, self.buffer = self.buffer[:n], self.buffer[n:]
        return out

    def _frame(self) -> tuple[int, bytes]:
        b0, b1 = self._read(2)
        size = b1 & 0x7F
        if size == 126:
            size = struct.unpack(">H", self._read(2))[0]
        elif size == 127:
            size = struct.unpack(">Q", self._read(8))[0]
        return b0 & 0x0F, self._read(size)

    def send(self, message: dict) -> None:
        data, mask = json.dumps(message).encode(), os.urandom(4)
        header = bytes([0x81]) + (
            bytes([0x80 | len(data)])
            if len(data) < 126
            else bytes([0x80 | 126]) + struct.pack(">H", len(data))
        )
        self.sock.sendall(header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def pump(self, seconds: float) -> None:
        """Reads frames for up to `seconds`: advertisements and message data."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.sock.settimeout(max(0.01, end - time.monotonic()))
            try:
                opcode, payload = self._frame()
            except socket.timeout:
                return
            if opcode == 1:
                message = json.loads(payload)
                if message.get("op") == "advertise":
                    self.channels.update({c["topic"]: c for c in message["channels"]})
            elif opcode == 2 and payload[0] == 1:  # message data: op, subscription, log time, CDR
                subscription = struct.unpack_from("<I", payload, 1)[0]
                self.received.setdefault(subscription, []).append(payload[13:])

    def subscribe(self, subscription: int, topic: str) -> None:
        self.send(
            {
                "op": "subscribe",
                "subscriptions": [{"id": subscription, "channelId": self.channels[topic]["id"]}],
            }
        )

    def close(self) -> None:
        self.sock.close()


def _connect(port: int, timeout: float) -> socket.socket:
    """A TCP connection to the relay once its server listens (it starts with the process)."""
    end = time.monotonic() + timeout
    while True:
        try:
            return socket.create_connection(("127.0.0.1", port), timeout=10.0)
        except ConnectionRefusedError:
            if time.monotonic() > end:
                raise
            time.sleep(0.1)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture()
def relay(tmp_path: Path):
    rclpy.init()
    node = rclpy.create_node("relay_test_publisher")
    port = _free_port()
    child = NodeProcess(
        "palm_bags",
        "foxglove_relay",
        arguments=["--port", str(port)],
        env=isolated_environment(int(os.environ["ROS_DOMAIN_ID"])),
        log_path=tmp_path / "foxglove_relay.log",
    ).start()
    try:
        yield node, port, child
    finally:
        child.stop()
        node.destroy_node()
        rclpy.try_shutdown()


def _spin_until(node, condition, timeout: float, client: FoxgloveClient | None = None) -> bool:
    def step() -> bool:
        rclpy.spin_once(node, timeout_sec=0.01)
        if client is not None:
            client.pump(0.05)
        return condition()

    return wait_until(step, timeout, period=0.0)


@pytest.mark.ros
def test_a_client_decodes_several_types_and_latched_topics_reach_a_late_one(relay):
    node, port, child = relay
    description = node.create_publisher(String, "/robot_description", LATCHED)
    static = node.create_publisher(TFMessage, "/tf_static", LATCHED)
    joints = node.create_publisher(JointState, "/joint_states", 100)
    description.publish(String(data="<robot name='r'/>"))
    static.publish(TFMessage(transforms=[TransformStamped(child_frame_id="laser_link")]))
    client = FoxgloveClient(port)
    try:
        topics = ("/robot_description", "/tf_static", "/joint_states")
        assert _spin_until(node, lambda: all(t in client.channels for t in topics), 30.0, client), (
            client.channels.keys(),
            (Path(child.log_path).read_text()),
        )
        channel = client.channels["/tf_static"]
        assert (channel["encoding"], channel["schemaName"], channel["schemaEncoding"]) == (
            "cdr",
            "tf2_msgs/msg/TFMessage",
            "ros2msg",
        )
        assert "geometry_msgs/TransformStamped[] transforms" in channel["schema"]
        assert joints.get_subscription_count() == 0  # no client watches it: no DDS subscription
        for subscription, topic in enumerate(topics, start=1):
            client.subscribe(subscription, topic)
        assert _spin_until(node, lambda: joints.get_subscription_count() == 1, 20.0, client)
        for i in range(5):
            joints.publish(JointState(name=["arm_joint"], position=[0.1 * i]))
        assert _spin_until(
            node,
            lambda: (
                len(client.received.get(3, [])) >= 5
                and 1 in client.received
                and 2 in client.received
            ),
            20.0,
            client,
        ), client.received.keys()
        assert deserialize_message(client.received[1][0], String).data == "<robot name='r'/>"
        assert (
            deserialize_message(client.received[2][0], TFMessage).transforms[0].child_frame_id
            == "laser_link"
        )
        positions = [deserialize_message(d, JointState).position[0] for d in client.received[3]]
        assert positions[-5:] == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])

        late = FoxgloveClient(port)  # the SDK does not latch: the relay re-sends
        try:
            assert _spin_until(node, lambda: "/tf_static" in late.channels, 10.0, late)
            late.subscribe(7, "/tf_static")
            assert _spin_until(node, lambda: 7 in late.received, 10.0, late)
            assert (
                deserialize_message(late.received[7][0], TFMessage).transforms[0].child_frame_id
                == "laser_link"
            )
        finally:
            late.close()
    finally:
        client.close()
    assert _spin_until(node, lambda: joints.get_subscription_count() == 0, 20.0), (
        "the DDS subscription outlived the last client"
    )


def test_package_assets_are_served_from_share_folders_only():
    assert b"<package" in package_asset("package://palm_bags/package.xml")
    assert package_asset("package://palm_bags/../../../../etc/passwd") is None
    assert package_asset("package://no_such_package/x") is None
    assert package_asset("file:///etc/passwd") is None
