# The stack's parameter file (stack.launch.xml gives it to every node). Placeholder until
# the shared values (issue 11, item 2) are written here: no parameter, so each node runs
# with its own defaults.
/**:
  ros__parameters: {}
