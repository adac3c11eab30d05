"""The tutorial report on the arm, as an application of ``cea_arm_model``: its scenarios
(``scenario``), every numbered result recomputed (``reproduce``) with its figures
(``figures``), the report's open-loop line (``open_loop``), closed-loop tracking runs on the
simulator's core (``tracking``) and the payload sweep past the report (``beyond``).

No ROS here. Units SI, angles in radians.
"""

from .open_loop import OpenLoopLine, open_loop_with_alpha, plan_line_open_loop
from .scenario import ReportScenario, load_report_scenario
from .tracking import TrackingRun, simulate_tracking

__all__ = [
    "load_report_scenario", "ReportScenario",
    "plan_line_open_loop", "open_loop_with_alpha", "OpenLoopLine",
    "simulate_tracking", "TrackingRun",
]
