"""The bringup's graph probe calls each service through one client for its life (no new DDS
endpoints per call, whose discovery took seconds under load), and a call nobody answers times out
with the reason."""

import json
import os
import subprocess
import sys

import pytest

from palm_common.process import isolated_environment

pytestmark = pytest.mark.ros

CHILD = """
import json, threading
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger
from palm_bringup.bringup import GraphProbe
from palm_common.process import exit_now

probe = GraphProbe()
server = rclpy.create_node("graph_probe_test_server")
calls = []

def answer(_request, response):
    calls.append(None)
    response.success, response.message = True, f"call {len(calls)}"
    return response

server.create_service(Trigger, "/graph_probe_test/ping", answer)
idle = rclpy.create_node("graph_probe_test_idle")  # never spun: its service never answers
idle.create_service(Trigger, "/graph_probe_test/unanswered", answer)
executor = SingleThreadedExecutor()
executor.add_node(server)
threading.Thread(target=executor.spin, daemon=True).start()
answers = [probe.call_trigger("/graph_probe_test/ping", 20.0) for _ in range(3)]
unanswered = probe.call_trigger("/graph_probe_test/unanswered", 1.0)
clients = [c.srv_name for c in probe.node.clients]
print(json.dumps({"answers": answers, "unanswered": unanswered, "clients": clients}), flush=True)
probe.close()
exit_now()  # as the nodes end: the spinning thread is not joined
"""


def test_each_service_is_called_through_one_client_and_an_unanswered_call_times_out():
    env = isolated_environment(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    out = subprocess.run(
        [sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=90
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["answers"] == [[True, "call 1"], [True, "call 2"], [True, "call 3"]]
    assert result["unanswered"] == [
        False,
        "service /graph_probe_test/unanswered did not answer within 1 s",
    ]
    assert sorted(result["clients"]) == [
        "/graph_probe_test/ping",
        "/graph_probe_test/unanswered",
    ]
