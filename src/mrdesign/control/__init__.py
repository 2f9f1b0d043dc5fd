"""Semi-active control of the MR dampers: sampled controllers, imperfect sensing, gains files."""
