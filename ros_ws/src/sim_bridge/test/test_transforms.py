"""/tf and /tf_static: the math against pinocchio's forward kinematics, the packed CDR against
rclpy's deserializer, and the live simulator: its transforms compose to the ground truth, every
frame_id it publishes resolves in the tree, the bag records both topics with upstream's hash."""

import math
import os
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from rclpy.serialization import deserialize_message
from tf2_msgs.msg import TFMessage

from sim_bridge.transforms import LinkTree, RobotTf, compose, invert

URDF = Path(__file__).resolve().parent.parent / "urdf"
UPSTREAM_TFMESSAGE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"


def _pinocchio_placements(urdf: str, joints: dict[str, float]):
    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    q = pin.neutral(model)
    for name, value in joints.items():
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 2:  # continuous: cos, sin
            q[joint.idx_q], q[joint.idx_q + 1] = math.cos(value), math.sin(value)
        else:
            q[joint.idx_q] = value
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    return lambda frame: data.oMf[model.getFrameId(frame)]


def _chain(transforms: dict[str, tuple[str, tuple]], frame: str, root: str = "world"):
    """The pose of `frame` in `root` composed along its parents (KeyError: does not resolve)."""
    pose = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    while frame != root:
        parent, step = transforms[frame]
        pose, frame = compose(step, pose), parent
    return pose


def _by_child(msg: TFMessage) -> dict[str, tuple[str, tuple]]:
    out = {}
    for t in msg.transforms:
        tr, rot = t.transform.translation, t.transform.rotation
        out[t.child_frame_id] = (
            t.header.frame_id,
            ((tr.x, tr.y, tr.z), (rot.x, rot.y, rot.z, rot.w)),
        )
    return out


def _se3(pose) -> pin.SE3:
    return pin.XYZQUATToSE3(np.array([*pose[0], *pose[1]], dtype=float))


@pytest.mark.parametrize("urdf_name", ["corner_robot.urdf", "platform_robot.urdf"])
def test_every_link_matches_pinocchio_forward_kinematics(urdf_name):
    urdf = (URDF / urdf_name).read_text()
    robot = RobotTf(urdf)
    rng = np.random.default_rng(4)
    names = [n for n in robot.tree.joints if n not in robot.tree.mimic]
    values = rng.uniform(-1.0, 1.0, len(names))
    joints = dict(zip(names, values))
    for follower, (leader, multiplier, offset) in robot.tree.mimic.items():
        joints[follower] = multiplier * joints[leader] + offset  # followers are not published
    placement = _pinocchio_placements(urdf, joints)
    tilt = np.array([0.0, 0.01, math.sin(0.6), math.cos(0.6)])
    base = ((0.4, -1.2, 0.003), tuple(tilt / np.linalg.norm(tilt)))
    box = ((2.0, 0.1, 0.15), (0.0, 0.0, math.sin(0.2), math.cos(0.2)))
    static = _by_child(deserialize_message(robot.static_message(3, 4), TFMessage))
    dynamic = deserialize_message(
        robot.message(3, 4, base, (0.5, -1.1, 1.25), names, values, [box]), TFMessage
    )
    assert all((t.header.stamp.sec, t.header.stamp.nanosec) == (3, 4) for t in dynamic.transforms)
    tree = {**static, **_by_child(dynamic)}
    assert set(tree) | {"world"} == robot.frames
    for link in robot.tree.frames:
        expected = _se3(base) * placement("base_link").actInv(placement(link))
        assert np.allclose(
            _se3(_chain(tree, link)).homogeneous, expected.homogeneous, atol=1e-12
        ), link
    assert np.allclose(_se3(_chain(tree, "box")).homogeneous, _se3(box).homogeneous)
    odom_base = tree["base_link"][1]
    assert odom_base[0] == pytest.approx((0.5, -1.1, 0.0))
    assert 2.0 * math.atan2(odom_base[1][2], odom_base[1][3]) == pytest.approx(1.25)


def test_a_mimic_joint_follows_its_leader_and_unsupported_joints_are_refused():
    tree = LinkTree((URDF / "corner_robot.urdf").read_text())
    q = tree.positions(["arm_joint"], [0.4])
    assert q[tree.joints.index("arm_coupler_joint")] == pytest.approx(-0.4)
    prismatic = (
        '<robot name="r"><link name="a"/><link name="b"/><joint name="slide" type="prismatic">'
        '<parent link="a"/><child link="b"/><axis xyz="1 0 0"/>'
        '<limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>'
    )
    with pytest.raises(ValueError, match="slide"):
        LinkTree(prismatic)


def test_invert_and_compose_are_inverse():
    pose = ((0.3, -2.0, 0.1), (0.1, -0.2, 0.3, math.sqrt(1 - 0.14)))
    identity = compose(pose, invert(pose))
    assert np.allclose(identity[0], 0.0, atol=1e-12)
    assert np.allclose(np.abs(identity[1]), (0.0, 0.0, 0.0, 1.0), atol=1e-12)


# -- the live simulator -------------------------------------------------------------------------
sys.path.insert(0, str(Path(__file__).parent))  # the shared client beside this file
from sim_node_client import running_sim  # noqa: E402


@pytest.fixture(scope="module")
def recorded_corner(tmp_path_factory):
    """The corner simulator with /tf at the ground truth's rate, and a recorder of everything."""
    from palm_common.process import NodeProcess, isolated_environment, wait_until

    tmp = tmp_path_factory.mktemp("tf")
    recorder = NodeProcess(
        "palm_bags",
        "bag_record",
        arguments=["-o", str(tmp / "bag"), "--all"],
        env=isolated_environment(int(os.environ["ROS_DOMAIN_ID"])),
        log_path=tmp / "bag_record.log",
    ).start()
    try:
        sim = running_sim("corner", tmp, tf_rate=25.0, ground_truth_rate=25.0)
        client = next(sim)
        # the recorder finds topics once they have publishers: wait until it takes both
        assert wait_until(
            lambda: all(
                any(
                    i.node_name == "bag_record"
                    for i in client.node.get_subscriptions_info_by_topic(t)
                )
                for t in ("/tf", "/tf_static")
            ),
            30.0,
        ), "the recorder never subscribed"
        yield client, recorder, tmp / "bag"
        sim.close()
    finally:
        recorder.stop()


@pytest.mark.ros
def test_live_transforms_compose_to_ground_truth_and_every_frame_resolves(recorded_corner):
    from geometry_msgs.msg import PoseStamped, Twist, Vector3
    from rclpy.qos import DurabilityPolicy, QoSProfile

    from palm_common.process import wait_until

    client, _, _ = recorded_corner
    node = client.node
    tf, truth, static = {}, {}, []
    node.create_subscription(
        TFMessage,
        "/tf_static",
        static.append,
        QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL),
    )
    node.create_subscription(
        TFMessage, "/tf", lambda m: tf.setdefault(_stamp(m.transforms[0]), m), 100
    )
    for name in ("base", "box", "palm"):
        node.create_subscription(
            PoseStamped,
            f"/sim/ground_truth/{name}",
            lambda m, n=name: truth.setdefault((_stamp(m), n), m),
            100,
        )
    client.command(arm_joint=0.3, palm_joint=-0.2)
    client.wait_sim(1.0, drive=Twist(angular=Vector3(z=0.5)))

    def common() -> list:  # /tf and ground truth published at the same step
        return sorted(s for s in list(tf) if all((s, n) in truth for n in ("base", "box", "palm")))

    # the rates differ (tf 20 Hz, the client's ground truth 25 Hz): every 0.2 s sim they meet
    assert wait_until(lambda: static and len(common()) >= 10, 30.0), len(common())
    stamps = common()
    tree = _by_child(static[0])
    for s in stamps:
        tree.update(_by_child(tf[s]))
        for frame, name in (("base_link", "base"), ("box", "box"), ("palm_link", "palm")):
            p = truth[(s, name)].pose
            expected = (
                (p.position.x, p.position.y, p.position.z),
                (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w),
            )
            assert np.allclose(
                _se3(_chain(tree, frame)).homogeneous, _se3(expected).homogeneous, atol=1e-6
            ), (s, frame)
    # every frame the simulator's messages name is in the tree, and the tree has one root
    frames = {"world"} | set(tree)
    for topic, msg in client.latest.items():
        header = getattr(msg, "header", None)
        if header is not None and header.frame_id:
            assert header.frame_id in frames, topic
    assert client.latest["/odom"].child_frame_id in frames
    for frame in tree:
        _chain(tree, frame)
    (info,) = node.get_publishers_info_by_topic("/tf")
    assert str(info.topic_type_hash) == UPSTREAM_TFMESSAGE_HASH


@pytest.mark.ros
def test_the_bag_carries_tf_and_tf_static(recorded_corner):
    from palm_bags.bag_reader import BagReader

    client, recorder, bag = recorded_corner
    client.wait_sim(1.0)
    recorder.stop()
    reader = BagReader(bag)
    counts = reader.summary().topics
    messages = {t: [m for m in reader.messages({t})] for t in ("/tf", "/tf_static")}
    assert len(messages["/tf_static"]) == 1 and len(messages["/tf"]) >= 10, counts
    frames = {
        t.child_frame_id for t in deserialize_message(messages["/tf"][0].data, TFMessage).transforms
    }
    assert {"odom", "base_link", "palm_pivot_link", "box"} <= frames


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
