"""plan_pickup over real DDS: no state yet, success, stale state, invalid parameters, an
unreachable task; between calls the planner takes no state stream."""

import time

import pytest
import rclpy
import rclpy.duration
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from palm_common.process import NodeProcess, isolated_environment, wait_until
from palm_planner.planner import REFERENCE_START

pytestmark = pytest.mark.ros


@pytest.fixture
def ros():  # per test: two planners on the domain would both answer /plan_pickup
    rclpy.init()  # first: if it fails, nothing has been started that would outlive the test
    # no simulator here: the planner (on sim time by default) is put on the system clock, the
    # clock this test's state stamps are taken from
    planner = NodeProcess(
        "palm_planner",
        "palm_planner",
        parameters={"use_sim_time": False},
        env=isolated_environment(),
    )
    node = rclpy.create_node("planner_test_client")
    try:
        planner.start()
        yield planner, node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        planner.stop()


def _call(node, client, request, timeout=30.0):
    future = client.call_async(request)
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    assert future.done(), "service call timed out"
    return future.result()


def _set(node, name, value):
    client = node.create_client(SetParameters, "/palm_planner/set_parameters")
    assert client.wait_for_service(timeout_sec=20.0)
    kind = (
        ParameterType.PARAMETER_INTEGER
        if isinstance(value, int)
        else ParameterType.PARAMETER_DOUBLE
    )
    pv = (
        ParameterValue(type=kind, integer_value=value)
        if isinstance(value, int)
        else ParameterValue(type=kind, double_value=value)
    )
    return _call(
        node, client, SetParameters.Request(parameters=[Parameter(name=name, value=pv)])
    ).results[0]


def test_plan_pickup_service(ros):
    planner, node = ros
    client = node.create_client(Trigger, "/plan_pickup")
    assert client.wait_for_service(timeout_sec=20.0)
    first = _call(node, client, Trigger.Request())  # nothing publishes yet
    assert not first.success and "no state received within state_timeout" in first.message

    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    joints = node.create_publisher(JointState, "/joint_states", qos)
    odom = node.create_publisher(Odometry, "/odom", qos)
    plans = []
    node.create_subscription(
        JointTrajectory,
        "/palm_planner/plan",
        plans.append,
        QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL),
    )

    state_age = [0.0]  # how old the published state's stamps are (s)

    def publish_state():
        stamp = (node.get_clock().now() - rclpy.duration.Duration(seconds=state_age[0])).to_msg()
        js = JointState(
            name=["arm_joint", "palm_joint"], position=[REFERENCE_START.arm, REFERENCE_START.palm]
        )
        od = Odometry()
        od.pose.pose.position.x = 2.5 - REFERENCE_START.distance
        js.header.stamp = od.header.stamp = stamp
        joints.publish(js)
        odom.publish(od)

    # a stream, as a simulator's: the planner subscribes at each call and takes the next message
    node.create_timer(0.02, publish_state)

    def planned(age: float = 0.0):
        state_age[0] = age
        return _call(node, client, Trigger.Request())

    assert wait_until(lambda: planned().success, timeout=30.0, period=0.2)
    answer = planned()
    assert answer.success and "PUSH" in answer.message and answer.message.endswith("deg")
    # the call's subscriptions end with it: no state stream is delivered between calls
    assert wait_until(
        lambda: node.count_subscribers("/joint_states") + node.count_subscribers("/odom") == 0,
        timeout=10.0,
    )
    assert wait_until(lambda: rclpy.spin_once(node, timeout_sec=0.1) or bool(plans), timeout=10.0)
    traj = plans[-1]
    assert traj.joint_names == ["base_wall_distance", "arm_joint", "palm_joint"]
    assert traj.points[0].positions[0] == pytest.approx(REFERENCE_START.distance, abs=1e-6)
    assert traj.points[-1].positions[2] == pytest.approx(0.0)

    refused = _set(node, "box_mass", -1.0)
    assert not refused.successful and refused.reason
    refused = _set(node, "distance_min", 2.0)
    assert not refused.successful and "distance_max" in refused.reason
    refused = _set(node, "palm_pivot_offset", 0.3)  # beyond the 0.24 m plate
    assert not refused.successful and "palm_length" in refused.reason

    stale = planned(age=5.0)  # the planner's clock is the system clock here, as the stamps'
    assert not stale.success and "old" in stale.message and "max_state_age" in stale.message
    assert planned().success  # fresh state again

    assert _set(node, "max_states", 1).successful
    stuck = planned()
    assert not stuck.success and "explored" in stuck.message
    assert (
        f"{REFERENCE_START.distance * 100:.1f} cm from the wall" in stuck.message
    )  # names the start
    assert _set(node, "max_states", 2000).successful
    assert planned().success  # the node keeps serving
    assert planner.poll() is None


def test_on_sim_time_the_planner_takes_the_clock_at_a_call_and_does_not_follow_it(tmp_path):
    """/clock was all the planner received between calls (100 Hz sim, each message a wake-up of
    its process): under sim time it now subscribes to /clock only for a call, with the state,
    and the state's age is measured against the /clock taken there."""
    from rosgraph_msgs.msg import Clock

    context = rclpy.Context()
    context.init()
    planner = NodeProcess("palm_planner", "palm_planner", env=isolated_environment())
    node = rclpy.create_node("sim_time_planner_client", context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        planner.start()
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        clock_pub = node.create_publisher(Clock, "/clock", qos)
        joints = node.create_publisher(JointState, "/joint_states", qos)
        odom = node.create_publisher(Odometry, "/odom", qos)
        sim = {"now": 1000.0, "age": 0.0}  # a simulated clock far from the system clock

        def tick():
            sim["now"] += 0.02
            clock_pub.publish(Clock(clock=_time_msg(sim["now"])))
            js = JointState(
                name=["arm_joint", "palm_joint"],
                position=[REFERENCE_START.arm, REFERENCE_START.palm],
            )
            od = Odometry()
            od.pose.pose.position.x = 2.5 - REFERENCE_START.distance
            js.header.stamp = od.header.stamp = _time_msg(sim["now"] - sim["age"])
            joints.publish(js)
            odom.publish(od)

        node.create_timer(0.02, tick)
        client = node.create_client(Trigger, "/plan_pickup")
        assert client.wait_for_service(timeout_sec=20.0)

        def call():
            future = client.call_async(Trigger.Request())
            executor.spin_until_future_complete(future, timeout_sec=30.0)
            assert future.done(), "service call timed out"
            return future.result()

        assert wait_until(lambda: call().success, timeout=30.0, period=0.2)
        sim["age"] = 5.0  # stamps 5 s of sim time old, though fresh on the system clock
        stale = call()
        assert not stale.success and "max_state_age" in stale.message, stale.message
        sim["age"] = 0.0
        # between calls nothing of the planner's subscribes to /clock (this client publishes it)
        assert wait_until(
            lambda: executor.spin_once(timeout_sec=0.05) or node.count_subscribers("/clock") == 0,
            timeout=10.0,
        )
    finally:
        node.destroy_node()
        context.try_shutdown()
        planner.stop()


def _time_msg(seconds: float):
    from builtin_interfaces.msg import Time

    return Time(sec=int(seconds), nanosec=int(round((seconds % 1.0) * 1e9)) % 1_000_000_000)
