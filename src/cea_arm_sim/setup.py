"""ament_python package cea_arm_sim."""
from setuptools import find_packages, setup

PACKAGE = "cea_arm_sim"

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
    description="Dynamics simulator node for the CEA-LIST 6R arm.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "sim = cea_arm_sim.sim_node:main",
        ],
    },
)
