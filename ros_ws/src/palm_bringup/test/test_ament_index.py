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
        assert path.is_file() and os.access(path, os.X_OK), f"ros2 run {package} {exe}: {path} missing"


def test_colcon_sees_ament_python_packages():
    out = subprocess.run([sys.executable, "-m", "colcon", "list"], cwd=WORKSPACE_SRC.parent,
                         capture_output=True, text=True, timeout=60, check=True).stdout
    kinds = dict((line.split()[0], line.split()[-1]) for line in out.splitlines() if line.strip())
    for package in PACKAGES:
        assert kinds.get(package) == "(ros.ament_python)", f"{package}: {kinds.get(package)}"
