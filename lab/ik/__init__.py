"""Offline IK: the solver benchmark (the paper's grasp targets, random poses, the reachability map)."""
