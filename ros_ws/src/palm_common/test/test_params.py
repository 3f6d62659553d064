"""ProjectNode's parameter table on a real rclpy node (in this process, no other node): the
descriptors it declares, the start values it refuses, and the run-time updates its on_set
callback refuses or its post_set callback applies."""

import math

import pytest
import rclpy
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from palm_common.params import BadParameter, ParamSpec, ProjectNode, exit_on_bad_parameter

pytestmark = pytest.mark.ros

TABLE = (
    ParamSpec("mode", "fast", "a mode", choices=("fast", "slow"), read_only=True),
    ParamSpec("low_limit", 1.0, "lower limit", 0.0, 10.0),
    ParamSpec("high_limit", 5.0, "upper limit", 0.0, 10.0, per_scenario={"big": 9.0}),
    ParamSpec("offset", 0.0, "unbounded"),
    ParamSpec("count", 3, "a count", 1, 10),
)


def limits_problem(values: dict) -> str | None:
    if values["low_limit"] >= values["high_limit"]:
        return "low_limit must be below high_limit"
    return None


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    ctx.try_shutdown()


class TableNode(ProjectNode):
    def __init__(self, context, overrides=(), scenario=None) -> None:
        super().__init__("table_node", context=context, parameter_overrides=list(overrides))
        self.applied: list[dict] = []
        self.values = self.declare_table(
            TABLE, scenario=scenario, check=limits_problem, apply=self.applied.append
        )


def test_the_table_is_declared_with_its_descriptors_and_defaults(context):
    node = TableNode(context, scenario="big")
    assert node.values == {
        "mode": "fast",
        "low_limit": 1.0,
        "high_limit": 9.0,  # the scenario's own default
        "offset": 0.0,
        "count": 3,
    }
    mode, limit, offset, count = node.describe_parameters(["mode", "low_limit", "offset", "count"])
    assert mode.read_only and mode.additional_constraints == "one of: fast, slow"
    assert mode.description == "a mode"
    assert limit.type == ParameterType.PARAMETER_DOUBLE and not limit.read_only
    assert [(r.from_value, r.to_value) for r in limit.floating_point_range] == [(0.0, 10.0)]
    assert not offset.floating_point_range and not offset.integer_range
    assert [(r.from_value, r.to_value, r.step) for r in count.integer_range] == [(1, 10, 1)]
    assert node.get_parameter("use_sim_time").value  # the project's default
    node.destroy_node()


@pytest.mark.parametrize(
    "given,line",
    [
        (
            ("low_limit", 11.0),
            "table_node: parameter 'low_limit' must be a number in [0, 10], got 11.0",
        ),
        (("count", 0), "table_node: parameter 'count' must be an integer in [1, 10], got 0"),
        (("count", 2.5), "table_node: parameter 'count' must be an integer in [1, 10], got 2.5"),
        (("mode", "moon"), "table_node: parameter 'mode' must be one of fast, slow, got 'moon'"),
        (("offset", math.inf), "table_node: parameter 'offset' must be a number, got inf"),
        (("low_limit", 6.0), "table_node: low_limit must be below high_limit"),
        (("use_sim_time", 3), "table_node: parameter 'use_sim_time' must be true or false, got 3"),
    ],
)
def test_a_bad_start_value_is_refused_in_one_line(context, given, line):
    with pytest.raises(BadParameter) as refused:
        TableNode(context, [Parameter(given[0], value=given[1])])
    assert str(refused.value) == line


def test_an_integer_start_value_of_a_double_is_that_double(context):
    node = TableNode(context, [Parameter("high_limit", value=7)])
    assert node.values["high_limit"] == 7.0
    assert node.describe_parameter("high_limit").type == ParameterType.PARAMETER_DOUBLE
    node.destroy_node()


def test_an_accepted_update_is_applied_after_it_is_set(context):
    node = TableNode(context)
    (result,) = node.set_parameters([Parameter("high_limit", value=8)])  # an integer: a double
    assert result.successful
    assert node.applied == [{"high_limit": 8.0}]
    assert node.get_parameter("high_limit").value == 8.0
    # two at once, which only together keep the rule: one check, one apply
    result = node.set_parameters_atomically(
        [Parameter("low_limit", value=8.5), Parameter("high_limit", value=9.5)]
    )
    assert result.successful
    assert node.applied[-1] == {"low_limit": 8.5, "high_limit": 9.5}
    node.destroy_node()


@pytest.mark.parametrize(
    "update,reason",
    [
        (("low_limit", 6.0), "low_limit must be below high_limit"),
        (("offset", math.nan), "offset: must be finite, got nan"),
        (("mode", "slow"), "read-only"),
        (("low_limit", 20.0), ""),  # rclpy's range refusal, from the descriptor
        (("count", "many"), ""),  # rclpy's type refusal
    ],
)
def test_a_refused_update_changes_nothing_and_says_why(context, update, reason):
    node = TableNode(context)
    before = {name: node.get_parameter(name).value for name in node.values}
    (result,) = node.set_parameters([Parameter(update[0], value=update[1])])
    assert not result.successful and reason in result.reason and result.reason
    assert {name: node.get_parameter(name).value for name in node.values} == before
    assert node.applied == []
    node.destroy_node()


def test_two_tables_on_one_node_check_and_apply_only_their_own(context):
    node = TableNode(context)
    other: list[dict] = []
    node.declare_table(
        (ParamSpec("rate", 10.0, "a rate", 1.0, 50.0),),
        check=lambda values: "rate is fixed" if values["rate"] != 10.0 else None,
        apply=other.append,
    )
    assert node.set_parameters([Parameter("offset", value=0.3)])[0].successful
    assert node.applied == [{"offset": 0.3}] and other == []
    assert not node.set_parameters([Parameter("rate", value=20.0)])[0].successful
    assert other == [] and node.applied == [{"offset": 0.3}]
    node.destroy_node()


def test_exit_on_bad_parameter_prints_the_line_and_exits_2(context, capsys):
    with pytest.raises(SystemExit) as ended, exit_on_bad_parameter():
        TableNode(context, [Parameter("mode", value="moon")])
    assert ended.value.code == 2
    assert capsys.readouterr().err == (
        "table_node: parameter 'mode' must be one of fast, slow, got 'moon'\n"
    )
