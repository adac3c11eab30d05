"""ament_python package cea_arm_model."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "cea_arm_model"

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
    description="The CEA-LIST 6R arm's model: parameters, kinematics, inverse kinematics, dynamics, trajectories, control laws, gain design and the simulator's core. Pure numpy/scipy/numba, no ROS import.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            # moved to cea_arm_report; the old names forward there with a deprecation line
            "beyond = cea_arm_model.moved_commands:beyond",
            "reproduce = cea_arm_model.moved_commands:reproduce",
            "urdf = cea_arm_model.urdf:main",
        ],
    },
)
