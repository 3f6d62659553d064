"""Test isolation for every test in the repository.

Each pytest run gets its own ROS_DOMAIN_ID (from its process id) and localhost-only discovery,
set before rclpy is imported anywhere, so parallel or leftover runs never cross-talk.
"""

import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
if "PALM_PICKUP_TEST_DOMAIN" in os.environ:
    os.environ["ROS_DOMAIN_ID"] = os.environ["PALM_PICKUP_TEST_DOMAIN"]
else:
    os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 200)
os.environ.setdefault("PYTHONUNBUFFERED", "1")
os.environ.setdefault("MPLBACKEND", "Agg")
