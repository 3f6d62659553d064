"""The policy node alone over DDS: idle state latched, parameter refusals, start refused without
data."""

from __future__ import annotations

import os
import time

import pytest
import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, SetParameters
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from std_srvs.srv import Trigger

from palm_common.process import NodeProcess, isolated_environment

pytestmark = pytest.mark.ros
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    rclpy.init()  # first: if it fails, nothing has been started that would outlive the test
    proc = NodeProcess(
        "refining_policy",
        "refining_policy",
        name="refining_policy",
        env=isolated_environment(int(os.environ["ROS_DOMAIN_ID"])),
        log_path=tmp_path_factory.mktemp("policy") / "policy.log",
    )
    node = rclpy.create_node("policy_node_test")
    try:
        proc.start()
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown()
        proc.stop()


def spin_until(node, predicate, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        if predicate():
            return True
    return False


def call(node, srv_type, name, request, timeout=15.0):
    client = node.create_client(srv_type, name)
    assert spin_until(node, client.service_is_ready, timeout), f"{name} not available"
    future = client.call_async(request)
    assert spin_until(node, future.done, timeout)
    node.destroy_client(client)
    return future.result()


def set_param(node, name, value: float):
    p = Parameter(
        name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    )
    return call(
        node,
        SetParameters,
        "/refining_policy/set_parameters",
        SetParameters.Request(parameters=[p]),
    ).results[0]


def test_idle_state_is_latched(policy):
    states = []
    policy.create_subscription(
        String, "/refining_policy/state", lambda m: states.append(m.data), LATCHED
    )
    assert spin_until(policy, lambda: states, 20.0)
    assert states[-1] == "idle"


def test_start_refused_without_sensors_and_cancel_without_trial(policy):
    answer = call(policy, Trigger, "/refining_policy/start", Trigger.Request())
    assert not answer.success and "no recent data" in answer.message and "odom" in answer.message
    answer = call(policy, Trigger, "/refining_policy/cancel", Trigger.Request())
    assert not answer.success and "no trial" in answer.message


def test_out_of_range_parameter_is_refused(policy):
    result = set_param(policy, "grid_resolution", 5.0)
    assert not result.successful


def test_inconsistent_table_is_refused_with_reason(policy):
    # A standoff beyond reach_radius cannot prepare the reach state: the table check says so.
    result = set_param(policy, "standoff", 0.9)
    assert not result.successful and "does not prepare 'reach'" in result.reason
    # The refusal changed nothing: a consistent value is still accepted afterwards.
    assert set_param(policy, "standoff", 0.55).successful


def test_scenario_is_read_only_and_names_its_choices(policy):
    value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="corner")
    result = call(
        policy,
        SetParameters,
        "/refining_policy/set_parameters",
        SetParameters.Request(parameters=[Parameter(name="scenario", value=value)]),
    ).results[0]
    assert not result.successful and "read-only" in result.reason
    descriptor = call(
        policy,
        DescribeParameters,
        "/refining_policy/describe_parameters",
        DescribeParameters.Request(names=["scenario"]),
    ).descriptors[0]
    assert descriptor.read_only and descriptor.additional_constraints == "one of: corner, platform"
