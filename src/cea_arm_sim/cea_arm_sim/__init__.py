"""Dynamics simulator node for the CEA-LIST 6R arm (the physics is cea_arm_model.simulation)."""
