"""ament_python package cea_arm_planner."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "cea_arm_planner"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["data/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="cea-arm developers",
    maintainer_email="cea-arm-dev@example.com",
    description="Trajectory planner node for the CEA-LIST 6R arm: quintic joint moves and Cartesian straight lines with joint-limit avoidance.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "planner = cea_arm_planner.planner_node:main",
        ],
    },
)
