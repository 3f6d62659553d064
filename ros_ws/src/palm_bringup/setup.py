"""ament_python package palm_bringup."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "palm_bringup"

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
        "Bringup for palm pickup: starts the node graph of a scenario as child processes, records "
        "a bag, runs a trial and prints its summary."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bringup = palm_bringup.bringup:main",
            "run_trials = palm_bringup.trials:main",
            "report = palm_bringup.report:main",
            "bag_render = palm_bringup.bag_render:main",
        ],
    },
)
