"""Inverse kinematics for NICOL's arms: GAIKPy and the baselines it is measured against, behind one interface."""
