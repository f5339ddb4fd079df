"""Pure kernels of the method on numpy arrays: sonar directions, frontierPoints and policies,
the traversable graph, motion, localization, repair targets, fault choice, coverage estimate."""
