"""ament_python package palm_planner."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "palm_planner"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Palm pickup maintainers",
    maintainer_email="maintainers@palm-pickup.dev",
    description=(
        "Quasistatic multi-contact mechanics of the palm paper, the A* palm pickup planner and the "
        "plan_pickup node."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "palm_planner = palm_planner.planner_node:main",
            "plot_plan = palm_planner.plot_plan:main",
        ],
    },
)
