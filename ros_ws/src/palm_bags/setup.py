"""ament_python package palm_bags."""

from setuptools import find_packages, setup

PACKAGE = "palm_bags"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        # Not a console script: its shebang blocks SIGINT/SIGTERM before Python starts.
        ("lib/" + PACKAGE, ["scripts/bag_record"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Palm pickup maintainers",
    maintainer_email="maintainers@palm-pickup.dev",
    description="MCAP bag tools compatible with rosbag2: record, play, info and reindex.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bag_play = palm_bags.bag_play:main",
            "bag_info = palm_bags.bag_info:main",
            "bag_reindex = palm_bags.bag_reindex:main",
            "foxglove_relay = palm_bags.foxglove_relay:main",
        ],
    },
)
