"""ament_python package cea_arm_bringup."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "cea_arm_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        ("share/" + PACKAGE + "/config", glob("config/*")),
        ("share/" + PACKAGE + "/launch", glob("launch/*")),
        ("share/" + PACKAGE + "/urdf", glob("urdf/*")),
        ("share/" + PACKAGE + "/foxglove", glob("foxglove/*")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="cea-arm developers",
    maintainer_email="cea-arm-dev@example.com",
    description="The CEA-LIST 6R arm's demo, the stack's parameter file and launch files.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "demo = cea_arm_bringup.demo:main",
            "arm_markers = cea_arm_bringup.arm_markers:main",
            "container = cea_arm_bringup.container:main",
            "rerun = cea_arm_bringup.rerun:main",
        ],
    },
)
