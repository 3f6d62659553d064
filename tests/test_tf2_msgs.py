"""The workspace's tf2_msgs is the upstream package: same types, same RIHS01 hashes.

Other ROS 2 machines only match our /tf if the type hash is upstream's (geometry2, jazzy), so
the build from the wheels' generators is checked against the published value, not just built.
"""

import json
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from rclpy.serialization import deserialize_message, serialize_message

# tf2_msgs/msg/TFMessage in ROS 2 Jazzy (geometry2 0.36), as every Jazzy machine computes it.
UPSTREAM_TFMESSAGE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"


def _hash(relative: str) -> str:
    """The type hash rosidl generated for one interface of the installed tf2_msgs."""
    share = Path(get_package_share_directory("tf2_msgs"))
    description = json.loads((share / relative).read_text())
    return description["type_hashes"][0]["hash_string"]


def test_tfmessage_hash_is_upstream() -> None:
    assert _hash("msg/TFMessage.json") == UPSTREAM_TFMESSAGE_HASH


def test_every_upstream_interface_is_built() -> None:
    from tf2_msgs.action import LookupTransform
    from tf2_msgs.msg import TF2Error, TFMessage
    from tf2_msgs.srv import FrameGraph

    assert TF2Error.TRANSFORM_ERROR == 6
    assert "frame_yaml" in FrameGraph.Response.get_fields_and_field_types()
    assert "advanced" in LookupTransform.Goal.get_fields_and_field_types()
    assert TFMessage.get_fields_and_field_types() == {
        "transforms": "sequence<geometry_msgs/TransformStamped>"
    }


def test_tfmessage_round_trips_through_cdr() -> None:
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = "odom", "base_link"
    t.transform.translation.x, t.transform.rotation.w = 1.5, 1.0
    back = deserialize_message(serialize_message(TFMessage(transforms=[t, t])), TFMessage)
    assert [x.child_frame_id for x in back.transforms] == ["base_link", "base_link"]
    assert back.transforms[1].transform.translation.x == 1.5
