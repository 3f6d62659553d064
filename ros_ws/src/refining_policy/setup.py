"""ament_python package refining_policy."""

from setuptools import find_packages, setup

PACKAGE = "refining_policy"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Palm pickup maintainers",
    maintainer_email="maintainers@palm-pickup.dev",
    description=(
        "Refining sequence of controllers (move-to-grasp): control-basis force/position "
        "controllers, navigation and the refining-policy state machine."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "controller = refining_policy.controller_node:main",
            "refining_policy = refining_policy.policy_node:main",
        ],
    },
)
