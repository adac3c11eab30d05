"""The CEA-LIST 6R arm's demo, the stack's parameter file and launch files."""
