"""The parameter table's rows without ROS: what a spec accepts, how it words a refusal, and the
tables it refuses to load."""

import math

import pytest

from palm_common.param_spec import ParamSpec

GAIN = ParamSpec("gain", 0.5, "a gain", 0.0, 2.0)
COUNT = ParamSpec("count", 3, "a count", 1, 10)
MODE = ParamSpec("mode", "fast", "a mode", choices=("fast", "slow"), read_only=True)
FLAG = ParamSpec("flag", False, "a flag")


def test_a_value_in_range_of_its_type_passes_and_an_integer_is_taken_for_a_float():
    assert GAIN.check(1.5) is None
    assert GAIN.check(2) is None  # `-p gain:=2`: an integer where a double is declared
    assert COUNT.check(10) is None
    assert MODE.check("slow") is None
    assert FLAG.check(True) is None


@pytest.mark.parametrize(
    "spec,value,reason",
    [
        (GAIN, 2.5, "gain: 2.5 is above the maximum 2.0"),
        (GAIN, -0.1, "gain: -0.1 is below the minimum 0.0"),
        (GAIN, math.nan, "gain: must be finite, got nan"),
        (GAIN, "high", "gain: expected float, got str"),
        (GAIN, True, "gain: expected float, got bool"),  # a bool is no number here
        (COUNT, 2.0, "count: expected int, got float"),  # a float is not taken for an integer
        (COUNT, 0, "count: 0 is below the minimum 1"),
        (MODE, "moon", "mode: must be one of fast, slow, got 'moon'"),
        (FLAG, 1, "flag: expected bool, got int"),
    ],
)
def test_a_bad_value_is_refused_with_a_reason_naming_the_parameter(spec, value, reason):
    assert spec.check(value) == reason


def test_what_a_spec_accepts_in_words():
    assert GAIN.allowed() == "a number in [0, 2]"
    assert COUNT.allowed() == "an integer in [1, 10]"
    assert MODE.allowed() == "one of fast, slow"
    assert FLAG.allowed() == "true or false"
    assert ParamSpec("name", "x", "a string").allowed() == "a string"
    assert ParamSpec("offset", 0.0, "unbounded").allowed() == "a number"


def test_a_scenario_default_replaces_the_plain_one_only_in_its_scenario():
    size = ParamSpec("size", 0.2, "a size", 0.05, 0.6, per_scenario={"platform": 0.2032})
    assert size.default_for("platform") == 0.2032
    assert size.default_for("corner") == 0.2
    assert size.default_for(None) == 0.2


@pytest.mark.parametrize(
    "row,problem",
    [
        (dict(name="g", default=3.0, description="", low=0.0, high=2.0), "above the maximum"),
        (dict(name="g", default=1.0, description="", low=0.0), "both low and high"),
        (
            dict(name="g", default=1.0, description="", per_scenario={"platform": 1}),
            "per-scenario 1 is not a float",
        ),
        (dict(name="m", default="x", description="", choices=("a", "b")), "one of a, b"),
    ],
)
def test_a_table_row_that_contradicts_itself_is_refused_when_it_loads(row, problem):
    with pytest.raises(ValueError, match=problem):
        ParamSpec(**row)
