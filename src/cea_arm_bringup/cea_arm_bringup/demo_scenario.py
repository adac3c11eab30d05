"""The report's demo scenario: three motions, in order, as goals for the planner.

1. the quintic of Q18/Q19 from ``q_di`` to ``q_df`` in 0.5 s (the simulator starts at q_di,
   its default ``initial_positions``, read from the same model data);
2. a minimum-time joint move to ``q_i`` (``time_from_start`` zero);
3. the straight line of Q9-Q11 from the tool position at ``q_i``, (-0.1, -0.7, 0.3) m,
   to (0.64, -0.10, 1.14) m at the planner's Cartesian speed (default 1 m/s) with
   null-space joint-limit avoidance.

Angles [rad], positions [m] in the base frame 0, durations [s]. The numbers are those of
the report's, read from its scenario file (``cea_arm_report.scenario``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cea_arm_report.scenario import load_report_scenario


@dataclass(frozen=True)
class JointMove:
    """A ``joint_goal``: goal configuration (6,) [rad], duration [s] (0 = minimum time)."""

    name: str
    goal: np.ndarray
    duration: float


@dataclass(frozen=True)
class CartesianLine:
    """A ``cartesian_goal``: target tool position (3,) [m] in frame 0."""

    name: str
    target: np.ndarray


@dataclass(frozen=True)
class Scenario:
    """The motions, in order."""

    motions: tuple


def report_scenario() -> Scenario:
    """The report's scenario, numbers from ``cea_arm_report.scenario.load_report_scenario``."""
    rep = load_report_scenario()
    end = ", ".join(f"{v:.2f}" for v in rep.line_end)
    return Scenario(
        motions=(
            JointMove(f"quintic q_di -> q_df in {rep.t_f:g} s", np.array(rep.q_df), float(rep.t_f)),
            JointMove("minimum-time joint move -> q_i", np.array(rep.q_i), 0.0),
            CartesianLine(f"straight line -> ({end}) m at the planner's speed", np.array(rep.line_end)),
        ),
    )
