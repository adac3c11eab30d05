"""Run a launch file with the genuine ROS 2 launch, as ``ros2 launch FILE name:=value...`` does.

    python run_launch_file.py FILE [name:=value ...]

A ``launch.LaunchService`` given the arguments, including an ``IncludeLaunchDescription``
of FILE (``AnyLaunchDescriptionSource``: the XML front end through launch_xml's entry
point) with them as launch arguments; the exit status is the service's (1 after a failure).
The system tests start it with the genuine launch packages on the path (conftest.py,
``genuine_launch``).
"""

import sys

import launch
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import AnyLaunchDescriptionSource


def main(argv) -> int:
    if not argv or any(":=" not in a for a in argv[1:]):
        print("usage: run_launch_file.py FILE [name:=value ...]", file=sys.stderr)
        return 2
    path, arguments = argv[0], [tuple(a.split(":=", 1)) for a in argv[1:]]
    service = launch.LaunchService(argv=argv[1:])
    service.include_launch_description(launch.LaunchDescription([
        IncludeLaunchDescription(AnyLaunchDescriptionSource(path), launch_arguments=arguments)]))
    return service.run()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
