"""Every executable is where `ros2 run <pkg> <exe>` looks, and every package is ament_python."""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_packages_with_prefixes

WORKSPACE_SRC = Path(__file__).resolve().parents[2]
PACKAGES = ("palm_bags", "palm_bringup", "palm_planner", "refining_policy", "sim_bridge")


def declared_executables(package: str) -> list[str]:
    """console_scripts names from the package's setup.py, read without running it."""
    tree = ast.parse((WORKSPACE_SRC / package / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == "console_scripts":
                    return [elt.value.split("=")[0].strip() for elt in value.elts]
    return []


def test_every_package_is_registered_in_the_ament_index():
    registered = get_packages_with_prefixes()
    for package in PACKAGES:
        assert package in registered, f"{package} missing from the ament index"


@pytest.mark.parametrize("package", PACKAGES)
def test_every_executable_is_installed_under_lib_package(package):
    executables = declared_executables(package)
    assert executables, f"{package} declares no executables"
    lib = Path(get_package_prefix(package)) / "lib" / package
    for exe in executables:
        path = lib / exe
        assert path.is_file() and os.access(path, os.X_OK), (
            f"ros2 run {package} {exe}: {path} missing"
        )


def test_colcon_sees_ament_python_packages():
    out = subprocess.run(
        [sys.executable, "-m", "colcon", "list"],
        cwd=WORKSPACE_SRC.parent,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    kinds = dict((line.split()[0], line.split()[-1]) for line in out.splitlines() if line.strip())
    for package in PACKAGES:
        assert kinds.get(package) == "(ros.ament_python)", f"{package}: {kinds.get(package)}"


def test_setup_puts_every_interface_the_nodes_use_on_the_ament_index():
    """`ros2 interface show sensor_msgs/msg/JointState` looks the package up in the ament index and
    reads share/<pkg>/msg/<Type>.msg: the wheels' index is in the venv's prefix, which setup.sh
    adds to AMENT_PREFIX_PATH (once, however often it is sourced)."""
    root = WORKSPACE_SRC.parents[1]
    interfaces = [
        "sensor_msgs/msg/JointState",
        "geometry_msgs/msg/WrenchStamped",
        "nav_msgs/msg/Odometry",
        "std_srvs/srv/Trigger",
        "rosgraph_msgs/msg/Clock",
        "trajectory_msgs/msg/JointTrajectory",
        "diagnostic_msgs/msg/DiagnosticStatus",
        "visualization_msgs/msg/MarkerArray",
        "rcl_interfaces/srv/SetParameters",
    ]
    probe = (
        "import sys; from ament_index_python.packages import get_package_share_directory as share; "
        "import os; print(os.environ['AMENT_PREFIX_PATH']); "
        "[print(os.path.join(share(i.split('/')[0]), *i.split('/')[1:]) + ('.srv' if '/srv/' in i "
        "else '.msg')) for i in sys.argv[1:]]"
    )
    out = subprocess.run(
        [
            "bash",
            "-c",
            ". scripts/setup.sh >/dev/null && . scripts/setup.sh >/dev/null && "
            'exec python -c "$0" "$@"',
            probe,
            *interfaces,
        ],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    prefixes, *files = out.stdout.splitlines()
    assert prefixes.split(":").count(str(root / ".venv")) == 1, prefixes
    assert len(files) == len(interfaces) and all(Path(f).is_file() for f in files), files
