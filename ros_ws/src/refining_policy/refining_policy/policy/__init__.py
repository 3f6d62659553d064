"""The refining policy without ROS: one `PolicyCore` stepping a scenario's state objects.

The node (refining_policy.policy_node) decodes messages into `Inputs`, calls `PolicyCore.step`
at each cycle and publishes the `Commands` it returns (docs/policy.md, "Code layout").
"""

from refining_policy.policy.config import PARAMETERS, TIMEOUTS, Config, make_config
from refining_policy.policy.core import SCENARIOS, PolicyCore
from refining_policy.policy.data import (
    Answer,
    Commands,
    Detection,
    Inputs,
    OdomSample,
    ScanSample,
    TfSample,
    WrenchSample,
)

__all__ = [
    "PARAMETERS",
    "TIMEOUTS",
    "SCENARIOS",
    "Answer",
    "Commands",
    "Config",
    "Detection",
    "Inputs",
    "OdomSample",
    "PolicyCore",
    "ScanSample",
    "TfSample",
    "WrenchSample",
    "make_config",
]
