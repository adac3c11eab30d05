"""ament_python package cea_arm_report."""
from setuptools import find_packages, setup

PACKAGE = "cea_arm_report"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["data/*"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="cea-arm developers",
    maintainer_email="cea-arm-dev@example.com",
    description="The tutorial report on the arm's model: its scenarios, every numbered result recomputed (reproduce), its figures, closed-loop tracking runs and the payload sweep past the report (beyond). No ROS import.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "beyond = cea_arm_report.beyond:main",
            "reproduce = cea_arm_report.reproduce:main",
        ],
    },
)
