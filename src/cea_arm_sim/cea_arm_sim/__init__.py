"""Dynamics simulator node for the CEA-LIST 6R arm, MCAP recorder, replay, bag tools and the demo."""
