"""The model's old command names, ``reproduce`` and ``beyond``, kept working: the commands
moved to ``cea_arm_report`` (the report's application). Each prints one deprecation line on
stderr naming the new command, then runs it with the same arguments.

The model does not depend on ``cea_arm_report`` (which depends on it): the new package is
imported only here, when an old name runs, and a missing one is said in one line.
"""

from __future__ import annotations

import sys


def _deprecated(command: str) -> None:
    print(f"{command}: `ros2 run cea_arm_model {command}` is deprecated; "
          f"run `ros2 run cea_arm_report {command}`", file=sys.stderr, flush=True)


def _missing(command: str, err: ModuleNotFoundError) -> int:
    print(f"{command}: the command moved to the package cea_arm_report, which is not installed ({err})",
          file=sys.stderr)
    return 1


def reproduce(argv=None) -> int:
    """``cea_arm_model reproduce``: ``cea_arm_report reproduce`` after a deprecation line."""
    _deprecated("reproduce")
    try:
        from cea_arm_report.reproduce import main
    except ModuleNotFoundError as err:
        return _missing("reproduce", err)
    return main(argv)


def beyond(argv=None) -> int:
    """``cea_arm_model beyond``: ``cea_arm_report beyond`` after a deprecation line."""
    _deprecated("beyond")
    try:
        from cea_arm_report.beyond import main
    except ModuleNotFoundError as err:
        return _missing("beyond", err)
    return main(argv)
