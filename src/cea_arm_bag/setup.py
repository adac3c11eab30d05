"""ament_python package cea_arm_bag."""
from setuptools import find_packages, setup

PACKAGE = "cea_arm_bag"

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
    maintainer="cea-arm developers",
    maintainer_email="cea-arm-dev@example.com",
    description="rosbag2-compatible MCAP recording, replay and inspection for the CEA-LIST 6R arm.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "recorder = cea_arm_bag.recorder:main",
            "replay = cea_arm_bag.replay:main",
            "bag = cea_arm_bag.bag_cli:main",
        ],
    },
)
