"""ament_python package palm_common."""

from setuptools import find_packages, setup

PACKAGE = "palm_common"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", ["config/fastdds_streams.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Palm pickup maintainers",
    maintainer_email="maintainers@palm-pickup.dev",
    description="ROS glue every palm pickup node shares: QoS profiles by meaning, polled inputs, "
    "the spin loop, angle and quaternion helpers.",
    license="Apache-2.0",
)
