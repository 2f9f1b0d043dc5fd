"""The physical MR damper and its models: gap flow, coil electrics and driver, force maps, virtual tests, Bouc-Wen."""
