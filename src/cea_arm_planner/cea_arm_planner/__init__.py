"""Trajectory planner node for the CEA-LIST 6R arm: quintic joint moves and Cartesian straight lines with joint-limit avoidance."""
